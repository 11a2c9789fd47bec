"""Table I of the paper, reproduced: every scenario x distance, the paper's figures beside ours."""

from __future__ import annotations

import csv
from pathlib import Path

from afford_jax.planner import PlannerParams, plan_scenario_in, scenario_environment
from afford_jax.scene import SCENARIO_NAMES, load_scenario

# The paper's Table I: scenario -> (affordance extraction ms, sampling size, affordance point
# cloud ms, octree ms, {distance m: (iterations, validations, expansion ms, planning s)}).
PAPER_TABLE1: dict[str, tuple] = {
    "scenario_1a": (
        250,
        707760,
        173,
        9.17,
        {2: (1044, 5024, 4.19, 4.41), 4: (2573, 12773, 4.21, 10.96), 6: (4690, 22174, 2.65, 12.76)},
    ),
    "scenario_1b": (
        253,
        707760,
        205,
        9.33,
        {2: (1065, 5363, 1.15, 1.25), 4: (1001, 5205, 1.20, 1.23), 6: (2811, 14203, 1.42, 4.12)},
    ),
    "scenario_2": (
        296,
        906572,
        276,
        9.52,
        {
            2: (2001, 9573, 5.76, 11.62),
            4: (3708, 16569, 3.40, 12.77),
            6: (4712, 21465, 3.22, 15.43),
        },
    ),
    "scenario_3": (
        358,
        660856,
        221,
        5.35,
        {2: (1007, 4894, 3.37, 3.42), 4: (1009, 4802, 2.15, 2.23), 6: (2008, 9558, 2.01, 4.16)},
    ),
    "scenario_4": (
        533,
        934268,
        295,
        8.26,
        {2: (459, 2211, 1.67, 0.78), 4: (1892, 9505, 2.30, 4.43), 6: (2400, 11647, 1.82, 4.51)},
    ),
}

COLUMNS = (
    "scenario",
    "distance_m",
    "found",
    "affordance_ms",
    "sampling_size",
    "point_cloud_ms",
    "index_ms",
    "iterations",
    "validations",
    "expansion_ms",
    "planning_s",
    "hand_contacts",
    "paper_affordance_ms",
    "paper_sampling_size",
    "paper_point_cloud_ms",
    "paper_octree_ms",
    "paper_iterations",
    "paper_validations",
    "paper_expansion_ms",
    "paper_planning_s",
)


def table1(
    scenarios=SCENARIO_NAMES,
    distances=None,
    params: PlannerParams | None = None,
    seed: int = 0,
    progress: bool = False,
) -> list[dict]:
    """One row per scenario x distance (the scenario's own distances by default), warm timings.

    Each configuration is planned twice: the first run compiles the kernels (executables are
    cached per process), the second is the one reported, so timings exclude compilation.
    """
    params = params or PlannerParams()
    configs = []
    for name in scenarios:
        sc = load_scenario(name)
        for d in sc.distances if distances is None else distances:
            configs.append((name, sc, float(d)))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(configs), desc="table1", unit="plan")
    rows = []
    for name, sc, d in configs:
        env = scenario_environment(
            name, seed, params.lam, field_cell=params.field_cell, robot=params.robot
        )
        plan_scenario_in(env, sc, d, params)  # compiles
        plan = plan_scenario_in(env, sc, d, params)
        s = plan.stats
        row = {
            "scenario": name,
            "distance_m": d,
            "found": plan.found,
            "affordance_ms": 1e3 * s["affordance_s"],
            "sampling_size": s["sampling_size"],
            "point_cloud_ms": 1e3 * s["point_cloud_s"],
            "index_ms": 1e3 * s["index_s"],
            "iterations": s["iterations"],
            "validations": s["validations"],
            "expansion_ms": s["expansion_ms_mean"],
            "planning_s": s["planning_s"],
            "hand_contacts": plan.hand_contacts,
        }
        paper = PAPER_TABLE1.get(name)
        if paper is not None:
            ae, ss, pc, oc, per = paper
            it, va, ex, pl = per.get(int(round(d)), (None,) * 4)
            row.update(
                paper_affordance_ms=ae,
                paper_sampling_size=ss,
                paper_point_cloud_ms=pc,
                paper_octree_ms=oc,
                paper_iterations=it,
                paper_validations=va,
                paper_expansion_ms=ex,
                paper_planning_s=pl,
            )
        rows.append(row)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return rows


def _fmt(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) < 100 else f"{v:,.0f}"
    if isinstance(v, int) and not isinstance(v, bool):
        return f"{v:,}"
    return str(v)


def to_markdown(rows: list[dict]) -> str:
    """The table with the paper's figure beside ours in each cell ("ours / paper")."""
    pairs = [
        ("affordance ms", "affordance_ms", "paper_affordance_ms"),
        ("sampling size", "sampling_size", "paper_sampling_size"),
        ("point cloud ms", "point_cloud_ms", "paper_point_cloud_ms"),
        ("index ms", "index_ms", "paper_octree_ms"),
        ("iterations", "iterations", "paper_iterations"),
        ("validations", "validations", "paper_validations"),
        ("expansion ms", "expansion_ms", "paper_expansion_ms"),
        ("planning s", "planning_s", "paper_planning_s"),
    ]
    head = [
        "scenario",
        "distance",
        "found",
        *(p[0] + " (ours / paper)" for p in pairs),
        "hand contacts",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r["scenario"], f"{r['distance_m']:g} m", str(r["found"])]
        cells += [f"{_fmt(r.get(a))} / {_fmt(r.get(b))}" for _, a, b in pairs]
        cells.append(str(r["hand_contacts"]))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_table1(rows: list[dict], out_dir: str | Path) -> tuple[Path, Path]:
    """``table1.md`` and ``table1.csv`` (one row per configuration, with a ``found`` column)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    md, cs = out / "table1.md", out / "table1.csv"
    md.write_text(to_markdown(rows))
    with cs.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(COLUMNS))
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k) for k in COLUMNS})
    return md, cs
