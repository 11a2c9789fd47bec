"""``afford-jax table1``: one CSV row per configuration with the paper's figures beside ours."""

import csv

from afford_jax.cli import main
from afford_jax.report import PAPER_TABLE1


def test_table1_writes_markdown_and_csv(tmp_path):
    code = main(
        ["table1", "--scenarios", "scenario_1b", "--distances", "2", "--out", str(tmp_path)]
    )
    assert code == 0
    rows = list(csv.DictReader((tmp_path / "table1.csv").open()))
    assert len(rows) == 1
    row = rows[0]
    assert row["scenario"] == "scenario_1b" and row["found"] == "True"
    assert int(row["paper_iterations"]) == PAPER_TABLE1["scenario_1b"][4][2][0]
    assert int(row["iterations"]) > 0 and int(row["validations"]) >= int(row["iterations"])
    md = (tmp_path / "table1.md").read_text()
    assert "iterations (ours / paper)" in md and "scenario_1b" in md


def test_table1_unknown_scenario_is_bad_input(capsys):
    assert main(["table1", "--scenarios", "no_such_room"]) == 2
    assert "no_such_room" in capsys.readouterr().err
