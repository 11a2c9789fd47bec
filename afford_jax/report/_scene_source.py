"""The scene of a plan, for drawing: from the plan's ``scene_source`` record when it has one.

A scenario plan carries the validated scenario itself, so it is drawn as planned even when
its YAML file was edited since (a note says so) or cannot be found. A cloud plan names the
cloud file by absolute path and sha256: a missing file is an error, a changed one a note. A
plan without the record (written before it existed) names a shipped scenario or a cloud file
(relative paths are tried from the current folder, then from the plan's folder).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from afford_jax._errors import BadInput

if TYPE_CHECKING:
    from afford_jax.planner._plan import PlanJSON


def check_scene(data: PlanJSON, plan_path: str | Path | None = None) -> list[str]:
    """Check that the plan's scene can be drawn; returns notes for the user.

    May complete ``data["scene_source"]`` (an absolute cloud path for an older plan).
    Raises :class:`~afford_jax.cli.BadInput` when it cannot be drawn.
    """
    from afford_jax.planner._source import file_sha256
    from afford_jax.scene import SCENARIO_NAMES

    where = f"plan {str(plan_path)!r}" if plan_path is not None else "the plan"
    src = data.get("scene_source")
    notes: list[str] = []
    if src is None:
        scene = str(data["scene"])
        if scene in SCENARIO_NAMES:
            notes.append(
                f"{where} records no scene source; drawing the shipped {scene} as it is now"
            )
            return notes
        candidates = [Path(scene)]
        if plan_path is not None and not Path(scene).is_absolute():
            candidates.append(Path(plan_path).resolve().parent / scene)
        for c in candidates:
            if c.is_file():
                data["scene_source"] = {"kind": "cloud", "path": str(c.resolve()), "seed": 0}
                notes.append(f"{where} records no scene source; drawing the cloud {str(c)!r}")
                return notes
        raise BadInput(
            f"{where}: its scene {scene!r} is neither a shipped scenario nor a cloud file found "
            "from here (plans written now record the scene's absolute path)"
        )
    if not isinstance(src, dict) or src.get("kind") not in ("scenario", "cloud", "array"):
        raise BadInput(f"{where}: field 'scene_source' is not a scene record")
    kind = src["kind"]
    if kind == "array":
        raise BadInput(
            f"{where} was planned in points given as an array; there is no scene to draw"
        )
    path = src.get("path")
    if kind == "scenario":
        if not isinstance(src.get("scenario"), dict):
            raise BadInput(f"{where}: field 'scene_source.scenario' is missing")
        if path is not None and Path(path).is_file() and src.get("sha256"):
            if file_sha256(path) != src["sha256"]:
                notes.append(
                    f"the scenario file {path!r} changed since planning; drawing the scene "
                    "as it was planned (recorded in the plan)"
                )
        elif path is not None:
            notes.append(
                f"the scenario file {path!r} is gone; drawing the scene recorded in the plan"
            )
        return notes
    if not path or not Path(path).is_file():
        raise BadInput(f"{where}: its cloud file {path!r} does not exist (moved or deleted?)")
    if src.get("sha256") and file_sha256(path) != src["sha256"]:
        notes.append(
            f"the cloud file {path!r} changed since planning (sha256 differs); "
            "drawing it as it is now, which is not the planned scene"
        )
    return notes


def scene_points(data: PlanJSON, seed: int = 0) -> tuple[np.ndarray, int]:
    """The scene cloud of a plan and the seed it was perceived with (see :func:`check_scene`)."""
    from afford_jax.scene import capture, load_cloud, load_scenario, parse_scenario

    src = data.get("scene_source")
    if src is None:
        scene = str(data["scene"])
        from afford_jax.scene import SCENARIO_NAMES

        if scene in SCENARIO_NAMES:
            return capture(load_scenario(scene), seed=seed), seed
        return load_cloud(scene), seed
    seed = int(src.get("seed", seed))
    if src["kind"] == "scenario":
        sc = parse_scenario(src["scenario"], source=src.get("path") or "<plan>")
        return capture(sc, seed=seed), seed
    if src["kind"] == "cloud":
        return load_cloud(src["path"]), seed
    raise BadInput("the plan was planned in points given as an array; there is no scene to draw")
