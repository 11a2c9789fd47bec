"""The ``scene_source`` record of a plan: what ``afford-jax show`` needs to redraw its scene.

``{"kind": "scenario", "name", "path", "sha256", "seed", "scenario"}`` for a scenario (the
YAML file's absolute path and the sha256 of its bytes, or ``None`` for a scenario built in
code, and the validated scenario itself, so the planned scene can be drawn even after the
file changed); ``{"kind": "cloud", "path", "sha256", "seed"}`` for a cloud file;
``{"kind": "array", "points", "seed"}`` for points given as an array (nothing to redraw from).
"""

from __future__ import annotations

import hashlib
from pathlib import Path


def file_sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with Path(path).open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def scenario_source(scenario, sc, seed: int) -> dict:
    """The record of a plan of ``sc``, loaded from ``scenario`` (name, path or Scenario)."""
    from afford_jax.scene import Scenario, scenario_path

    path = None
    if not isinstance(scenario, Scenario):
        p = Path(scenario)
        path = p if p.suffix.lower() in (".yaml", ".yml") or p.is_file() else None
        path = (path or scenario_path(str(scenario))).resolve()
    return {
        "kind": "scenario",
        "name": sc.name,
        "path": None if path is None else str(path),
        "sha256": None if path is None else file_sha256(path),
        "seed": int(seed),
        "scenario": sc.model_dump(mode="json"),
    }


def cloud_source(cloud, n_points: int, seed: int) -> dict:
    """The record of a plan of a cloud file (a path) or of an array of ``n_points`` points."""
    if isinstance(cloud, (str, Path)):
        p = Path(cloud).resolve()
        return {"kind": "cloud", "path": str(p), "sha256": file_sha256(p), "seed": int(seed)}
    return {"kind": "array", "points": int(n_points), "seed": int(seed)}
