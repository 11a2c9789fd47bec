"""``afford-jax show``: a plan JSON becomes a PNG and an interactive HTML view."""

from afford_jax.cli import main


def test_show_writes_png_and_html(tmp_path):
    plan = tmp_path / "plan.json"
    assert main(["plan", "scenario_1b", "--distance", "1", "--out", str(plan)]) == 0
    png, html = tmp_path / "plan.png", tmp_path / "plan.html"
    assert main(["show", str(plan), "--out", str(png), "--html", str(html)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert "plotly" in html.read_text()[:5000].lower()


def test_show_rejects_a_file_that_is_no_plan(tmp_path, capsys):
    bad = tmp_path / "x.json"
    bad.write_text('{"schema": "something/else"}')
    assert main(["show", str(bad), "--out", str(tmp_path / "p.png")]) == 2
    assert "not an afford_jax plan" in capsys.readouterr().err
