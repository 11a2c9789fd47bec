"""Robot profiles: the YAML data file that turns a URDF into a planning robot.

A profile names the URDF, the root link, the robot's forward direction in the
root link's frame, the four contact end effectors (link, contact-point offset
in that link's frame, the joints of the limb that moves it) and a neutral
standing pose. Shipped profiles live in ``robot/profiles/<name>.yaml``.
"""

from __future__ import annotations

import dataclasses
import site
import sys
from pathlib import Path
from typing import Any

import numpy as np
import yaml

EE_NAMES: tuple[str, str, str, str] = ("LH", "RH", "LF", "RF")
PROFILE_DIR = Path(__file__).parent / "profiles"


@dataclasses.dataclass(frozen=True)
class EndEffectorSpec:
    """One contact end effector of a profile."""

    link: str
    offset: np.ndarray  # (3,) contact point in the link frame
    chain: tuple[str, ...]  # joint names of the limb that moves it


@dataclasses.dataclass(frozen=True)
class RobotProfile:
    """A parsed, not yet URDF-checked, robot profile."""

    name: str
    urdf_path: Path
    root_link: str
    forward: np.ndarray  # (3,) forward direction in the root-link frame (horizontal)
    up: np.ndarray  # (3,) up direction in the root-link frame
    end_effectors: dict[str, EndEffectorSpec]
    neutral: dict[str, float]
    source: Path
    demo_scale: float = 1.0
    """The synthetic demonstrator's size against ARMAR-4's, by which the pose model's walks
    are retargeted (``afford_jax.posemodel``): the ratio of the neutral root heights."""
    affordance: dict = dataclasses.field(default_factory=dict)
    """Overrides of the support affordance's effector parameters (``affordance/params.yaml``
    ``effectors``): ``{"hand": {"half_size": [x, y], "height_band": [4 numbers]}, "foot":
    {...}}``; empty: the shipped ones (ARMAR-4's palm and sole)."""


def available_profiles() -> list[str]:
    return sorted(p.stem for p in PROFILE_DIR.glob("*.yaml"))


def _resolve_urdf(spec: Any, where: Path) -> Path:
    """``urdf:`` is ``{armar: NAME}``, ``{example_robot_data: REL_PATH}`` or ``{path: FILE}``."""
    if not isinstance(spec, dict) or len(spec) != 1:
        raise ValueError(
            f"profile {where}: 'urdf' must be one of {{armar: NAME}}, {{example_robot_data: PATH}}, {{path: FILE}}"
        )
    ((kind, value),) = spec.items()
    if kind == "armar":
        from armar import urdf_provider

        return Path(urdf_provider.get_path_to_urdf_file(str(value)))
    if kind == "example_robot_data":
        # The wheel installs its data under <site-packages>/cmeel.prefix/share/example-robot-data.
        for base in dict.fromkeys([*site.getsitepackages(), *sys.path]):
            cand = Path(base) / "cmeel.prefix/share/example-robot-data/robots" / str(value)
            if cand.is_file():
                return cand
        raise ValueError(
            f"profile {where}: {value!r} not found; it needs the example-robot-data package (pip install example-robot-data)"
        )
    if kind == "path":
        p = Path(str(value))
        return p if p.is_absolute() else (where.parent / p)
    raise ValueError(
        f"profile {where}: unknown urdf source {kind!r}; available: armar, example_robot_data, path"
    )


def _vec3(value: Any, what: str, where: Path) -> np.ndarray:
    arr = np.asarray(value, dtype=float) if isinstance(value, (list, tuple)) else np.zeros(0)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"profile {where}: {what} must be 3 finite numbers, got {value!r}")
    return arr


def load_profile(name_or_path: str | Path) -> RobotProfile:
    """Read a shipped profile by name, or a profile YAML by path."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.is_file():
        path = p
    else:
        path = PROFILE_DIR / f"{name_or_path}.yaml"
        if not path.is_file():
            raise ValueError(
                f"unknown robot profile {str(name_or_path)!r}; available: {available_profiles()}"
            )
    if not path.is_file():
        raise ValueError(f"robot profile file not found: {path}")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"profile {path} is not valid YAML: {exc}") from exc
    if not isinstance(data, dict):
        raise ValueError(f"profile {path}: expected a mapping at the top level")
    required = ("name", "urdf", "root_link", "forward", "end_effectors")
    missing = [k for k in required if k not in data]
    if missing:
        raise ValueError(f"profile {path}: missing keys {missing}")
    ees_raw = data["end_effectors"]
    if not isinstance(ees_raw, dict) or sorted(ees_raw) != sorted(EE_NAMES):
        got = sorted(ees_raw) if isinstance(ees_raw, dict) else ees_raw
        raise ValueError(
            f"profile {path}: end_effectors must be exactly {list(EE_NAMES)}, got {got}"
        )
    ees = {}
    for ee in EE_NAMES:
        spec = ees_raw[ee]
        if not isinstance(spec, dict) or "link" not in spec or "chain" not in spec:
            raise ValueError(
                f"profile {path}: end effector {ee} needs 'link', 'chain' (and 'offset')"
            )
        chain = spec["chain"]
        if not isinstance(chain, list) or not chain or not all(isinstance(j, str) for j in chain):
            raise ValueError(
                f"profile {path}: end effector {ee} 'chain' must be a non-empty list of joint names"
            )
        ees[ee] = EndEffectorSpec(
            str(spec["link"]),
            _vec3(spec.get("offset", [0, 0, 0]), f"{ee} offset", path),
            tuple(chain),
        )
    forward = _vec3(data["forward"], "forward", path)
    up = _vec3(data.get("up", [0, 0, 1]), "up", path)
    if (
        abs(float(forward @ up)) > 1e-6
        or np.linalg.norm(forward) < 1e-9
        or np.linalg.norm(up) < 1e-9
    ):
        raise ValueError(
            f"profile {path}: forward {forward} and up {up} must be non-zero and orthogonal"
        )
    neutral = data.get("neutral", {}) or {}
    if not isinstance(neutral, dict) or not all(
        isinstance(v, (int, float)) for v in neutral.values()
    ):
        raise ValueError(f"profile {path}: 'neutral' must map joint names to angles")
    demo_scale = data.get("demo_scale", 1.0)
    if not isinstance(demo_scale, (int, float)) or not 0.3 <= float(demo_scale) <= 3.0:
        raise ValueError(
            f"profile {path}: demo_scale must be a number in [0.3, 3], got {demo_scale!r}"
        )
    return RobotProfile(
        name=str(data["name"]),
        urdf_path=_resolve_urdf(data["urdf"], path),
        root_link=str(data["root_link"]),
        forward=forward / np.linalg.norm(forward),
        up=up / np.linalg.norm(up),
        end_effectors=ees,
        neutral={str(k): float(v) for k, v in neutral.items()},
        source=path,
        demo_scale=float(demo_scale),
        affordance=_affordance(data.get("affordance"), path),
    )


_EFFECTOR_KEYS = {"half_size": 2, "height_band": 4}


def _affordance(value: Any, where: Path) -> dict:
    """The profile's ``affordance:`` (effector -> key -> numbers), checked."""
    if value is None:
        return {}
    if not isinstance(value, dict) or not set(value) <= {"hand", "foot"}:
        raise ValueError(
            f"profile {where}: 'affordance' maps hand and/or foot to their parameters, got {value!r}"
        )
    out: dict = {}
    for eff, spec in value.items():
        if not isinstance(spec, dict) or not set(spec) <= set(_EFFECTOR_KEYS):
            raise ValueError(
                f"profile {where}: affordance.{eff} may set {sorted(_EFFECTOR_KEYS)}, got {spec!r}"
            )
        out[eff] = {}
        for key, n in _EFFECTOR_KEYS.items():
            if key not in spec:
                continue
            arr = np.asarray(spec[key], float) if isinstance(spec[key], list) else np.zeros(0)
            ok = bool(arr.shape == (n,) and np.all(np.isfinite(arr)) and np.all(arr >= 0))
            if ok and key == "height_band":
                ok = bool(np.all(np.diff(arr) >= 0))
            if not ok:
                raise ValueError(
                    f"profile {where}: affordance.{eff}.{key} must be {n} non-negative numbers"
                    f"{' in increasing order' if key == 'height_band' else ''}, got {spec[key]!r}"
                )
            out[eff][key] = [float(v) for v in arr]
    return out
