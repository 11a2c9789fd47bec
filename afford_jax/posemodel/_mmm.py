"""MMM XML motions (KIT Whole-Body Human Motion Database format), legacy and 2.0.

Legacy files hold ``<MMM><Motion name=..><JointOrder><Joint name=../>..</JointOrder>
<MotionFrames><MotionFrame><Timestep>t</Timestep><RootPosition>x y z</RootPosition>
<RootRotation>r p y</RootRotation><JointPosition>q..</JointPosition></MotionFrame>..``;
MMM 2.0 (``<MMM version="2.0">``) keeps the root in a ``ModelPose`` sensor and the
joints in a ``Kinematic`` sensor, each with ``<Measurement timestep="t">`` entries.

Units: MMM stores root positions in millimetres (``position_scale=1e-3`` converts to
metres), angles in radians; ``RootRotation`` is roll-pitch-yaw (R = Rz(y) Ry(p) Rx(r)).
The root pose is taken as the world pose of the robot's root link as is. Joint names
map onto the robot's joints by name (or through ``joint_map``); robot joints missing
from the file stay at the robot's neutral value and file joints the robot lacks are
reported in ``MmmMotion.unknown_joints``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from afford_jax.posemodel._motion import Motion


@dataclass(frozen=True)
class MmmMotion:
    """A motion read from an MMM file, and the file joints that the robot does not have."""

    motion: Motion
    unknown_joints: tuple[str, ...]
    missing_joints: tuple[str, ...]


def _floats(el, what: str, path) -> np.ndarray:
    if el is None or el.text is None:
        raise ValueError(f"{path}: missing <{what}>")
    try:
        return np.array([float(v) for v in el.text.split()], dtype=np.float64)
    except ValueError as exc:
        raise ValueError(f"{path}: <{what}> is not a list of numbers: {el.text[:40]!r}") from exc


def _parse(path: Path):
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ValueError(f"{path}: not valid XML ({exc})") from exc
    motion = root.find("Motion") if root.tag == "MMM" else None
    if motion is None:
        raise ValueError(f"{path}: not an MMM file (expected <MMM><Motion ...>)")
    name = motion.get("name", path.stem)
    t, pos, rpy, qs = [], [], [], []
    if root.get("version", "").startswith("2"):
        found = motion.find("Sensors")
        sensors = [] if found is None else list(found)
        pose = [s for s in sensors if s.get("type") == "ModelPose"]
        kin = [s for s in sensors if s.get("type") == "Kinematic"]
        if not pose or not kin:
            raise ValueError(f"{path}: MMM 2.0 motion needs ModelPose and Kinematic sensors")
        joints = []
        for k in kin:
            conf = k.find("Configuration")
            if conf is None:
                raise ValueError(f"{path}: a Kinematic sensor has no Configuration")
            joints += [j.get("name") for j in conf.findall("Joint")]
        pose_m = pose[0].find("Measurements")
        pose_ms = (pose_m if pose_m is not None else pose[0]).findall("Measurement")
        for m in pose_ms:
            stamp = m.get("timestep")
            if stamp is None:
                raise ValueError(f"{path}: a ModelPose measurement has no timestep")
            t.append(float(stamp))
            pos.append(_floats(m.find("RootPosition"), "RootPosition", path))
            rpy.append(_floats(m.find("RootRotation"), "RootRotation", path))
        per_sensor = []
        for k in kin:
            km = k.find("Measurements")
            per_sensor.append(
                [
                    _floats(m.find("JointPosition"), "JointPosition", path)
                    for m in (km if km is not None else k).findall("Measurement")
                ]
            )
        if any(len(s) != len(t) for s in per_sensor):
            raise ValueError(f"{path}: sensors have different numbers of measurements")
        qs = [np.concatenate(v) for v in zip(*per_sensor, strict=False)] if per_sensor else []
    else:
        order = motion.find("JointOrder")
        joints = [] if order is None else [j.get("name") for j in order.findall("Joint")]
        frames = motion.find("MotionFrames")
        for f in [] if frames is None else frames.findall("MotionFrame"):
            t.append(float(_floats(f.find("Timestep"), "Timestep", path)[0]))
            pos.append(_floats(f.find("RootPosition"), "RootPosition", path))
            rpy.append(_floats(f.find("RootRotation"), "RootRotation", path))
            qs.append(_floats(f.find("JointPosition"), "JointPosition", path))
    if len(t) < 2:
        raise ValueError(f"{path}: motion {name!r} has {len(t)} frames, need at least 2")
    bad = [i for i, q in enumerate(qs) if len(q) != len(joints)]
    if bad:
        raise ValueError(
            f"{path}: frame {bad[0]} has {len(qs[bad[0]])} joint values, {len(joints)} joints"
        )
    if any(len(p) != 3 for p in pos) or any(len(r) != 3 for r in rpy):
        raise ValueError(f"{path}: RootPosition and RootRotation need 3 values each")
    return (
        name,
        joints,
        np.array(t),
        np.array(pos),
        np.array(rpy),
        np.array(qs).reshape(len(t), len(joints)),
    )


def read_mmm(
    path: str | Path,
    robot,
    boxes: np.ndarray | None = None,
    joint_map: dict[str, str] | None = None,
    position_scale: float = 1e-3,
) -> MmmMotion:
    """Read an MMM motion (legacy or 2.0) as a :class:`Motion` of ``robot``."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no MMM file at {path}")
    name, joints, t, pos, rpy, qs = _parse(path)
    if not (np.isfinite(pos).all() and np.isfinite(rpy).all() and np.isfinite(qs).all()):
        raise ValueError(f"{path}: non-finite values in the motion")
    if np.any(np.diff(t) <= 0):
        raise ValueError(f"{path}: timesteps must increase")
    joint_map = joint_map or {}
    index = {n: i for i, n in enumerate(robot.joint_names)}
    q = np.broadcast_to(np.asarray(robot.neutral, dtype=np.float64), (len(t), len(index))).copy()
    unknown, used = [], set()
    for c, j in enumerate(joints):
        target = joint_map.get(j, j)
        if target in index:
            q[:, index[target]] = qs[:, c]
            used.add(target)
        else:
            unknown.append(j)
    quat = Rotation.from_euler("xyz", rpy).as_quat()[:, [3, 0, 1, 2]]  # scipy gives x, y, z, w
    root = np.concatenate([pos * position_scale, quat], axis=1)
    boxes = (
        np.zeros((0, 5)) if boxes is None else np.asarray(boxes, dtype=np.float64).reshape(-1, 5)
    )
    missing = tuple(n for n in robot.joint_names if n not in used)
    return MmmMotion(Motion(name, t - t[0], root, q, boxes), tuple(unknown), missing)


def write_mmm(motion: Motion, joint_names, path: str | Path, version: str = "legacy") -> None:
    """Write a motion as MMM XML (root positions in millimetres)."""
    if version not in ("legacy", "2.0"):
        raise ValueError(f"unknown MMM version {version!r}; available: ['legacy', '2.0']")
    rpy = Rotation.from_quat(motion.root[:, [4, 5, 6, 3]]).as_euler("xyz")
    pos = motion.root[:, :3] * 1e3
    fmt = lambda v: " ".join(f"{x:.9g}" for x in v)  # noqa: E731
    top = ET.Element("MMM", {"version": "2.0"} if version == "2.0" else {})
    mot = ET.SubElement(top, "Motion", {"name": motion.name})
    if version == "legacy":
        order = ET.SubElement(mot, "JointOrder")
        for j in joint_names:
            ET.SubElement(order, "Joint", {"name": j})
        frames = ET.SubElement(mot, "MotionFrames")
        for k in range(len(motion.t)):
            f = ET.SubElement(frames, "MotionFrame")
            ET.SubElement(f, "Timestep").text = f"{motion.t[k]:.9g}"
            ET.SubElement(f, "RootPosition").text = fmt(pos[k])
            ET.SubElement(f, "RootRotation").text = fmt(rpy[k])
            ET.SubElement(f, "JointPosition").text = fmt(motion.q[k])
    else:
        ET.SubElement(mot, "Model", {"path": "robot.xml"})
        sensors = ET.SubElement(mot, "Sensors")
        pose = ET.SubElement(sensors, "Sensor", {"type": "ModelPose", "version": "1.0"})
        ET.SubElement(pose, "Configuration")
        pm = ET.SubElement(pose, "Measurements")
        kin = ET.SubElement(sensors, "Sensor", {"type": "Kinematic", "version": "1.0"})
        conf = ET.SubElement(kin, "Configuration")
        for j in joint_names:
            ET.SubElement(conf, "Joint", {"name": j})
        km = ET.SubElement(kin, "Measurements")
        for k in range(len(motion.t)):
            m = ET.SubElement(pm, "Measurement", {"timestep": f"{motion.t[k]:.9g}"})
            ET.SubElement(m, "RootPosition").text = fmt(pos[k])
            ET.SubElement(m, "RootRotation").text = fmt(rpy[k])
            m = ET.SubElement(km, "Measurement", {"timestep": f"{motion.t[k]:.9g}"})
            ET.SubElement(m, "JointPosition").text = fmt(motion.q[k])
    ET.ElementTree(top).write(path, encoding="utf-8", xml_declaration=True)


def tokens_from_mmm_folder(
    path: str | Path,
    robot="armar4",
    surfaces=None,
    joint_map: dict[str, str] | None = None,
    vocab=None,
) -> list[list[str]]:
    """Token sentences of every ``*.xml`` MMM motion in a folder (sorted by file name).

    ``robot``: a profile name or a loaded ``Robot``. ``surfaces``: support surfaces
    besides the floor, rows ``(x0, x1, y0, y1, z)`` in metres, either one array for all
    files or a dict file name -> array. ``vocab``: default the shipped vocabulary.
    """
    from afford_jax.posemodel._motion import analyse_motion
    from afford_jax.posemodel._pipeline import tokens_and_transitions
    from afford_jax.posemodel._vocabulary import load_vocabulary

    folder = Path(path)
    if not folder.is_dir():
        raise ValueError(f"MMM folder {folder} does not exist or is not a folder")
    files = sorted(folder.glob("*.xml"))
    if not files:
        raise ValueError(f"no *.xml MMM files in {folder}")
    if isinstance(robot, str):
        from afford_jax.robot import Robot

        robot = Robot.load(robot)
    vocab = load_vocabulary(robot.name, robot) if vocab is None else vocab
    motions = []
    for f in files:
        boxes = surfaces.get(f.name) if isinstance(surfaces, dict) else surfaces
        motions.append(read_mmm(f, robot, boxes, joint_map).motion)
    analyses = [analyse_motion(robot, m) for m in motions]
    return tokens_and_transitions(vocab, motions, analyses)[0]
