"""Robot descriptions: a declarative card plus the URDF it names, loaded with pinocchio.

A card (YAML) holds what the URDF does not: foot frames, limits used by the RL task, hip height
``r0``, the number of legs in a SLIP stance, a nominal posture and target speeds. The URDF comes
from the installed ``example-robot-data`` package (never from the network) or from a path.
"""
from __future__ import annotations

import importlib.metadata
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import yaml

CARDS_DIR = Path(__file__).parent / "cards"


class RobotError(ValueError):
    """A robot card or URDF is missing or malformed."""


def known_robots() -> list[str]:
    """Names of the robot cards shipped with symslip."""
    return sorted(p.stem for p in CARDS_DIR.glob("*.yaml"))


@lru_cache(maxsize=1)
def example_robot_data_dir() -> Path:
    """``robots/`` folder of the installed example-robot-data package (cmeel layout)."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as exc:
        raise RobotError("example-robot-data is not installed: pip install example-robot-data") from exc
    for f in dist.files or ():
        parts = Path(str(f)).parts
        if "example-robot-data" in parts and "robots" in parts:
            i = parts.index("robots")
            return Path(dist.locate_file(Path(*parts[: i + 1])))
    raise RobotError("example-robot-data is installed but ships no robots/ folder")


@dataclass(frozen=True)
class Limits:
    """Symmetric joint limits |q| <= position, |q̇| <= velocity, |τ| <= torque (per joint)."""

    position: np.ndarray
    velocity: np.ndarray
    torque: np.ndarray


@dataclass(frozen=True)
class PDGains:
    """Joint PD gains of the card's ``pd`` field: τ = kp (q* − q) − kd q̇ with the action a ∈ [−1, 1]^n
    setting q* = nominal posture + action_scale · a (per joint)."""

    kp: np.ndarray
    kd: np.ndarray
    action_scale: np.ndarray


@dataclass(frozen=True, eq=False)
class Robot:
    """Static robot description (pinocchio *model*; simulation state lives elsewhere)."""

    name: str
    urdf_path: Path
    model: pin.Model
    joint_names: tuple[str, ...]
    feet: tuple[str, ...]
    limits: Limits
    r0: float
    n_stance_legs: int
    nominal_posture: np.ndarray
    speeds: tuple[float, ...]
    card_path: Path | None = None
    pd: PDGains | None = None
    alternating_stances: tuple[tuple[str, ...], tuple[str, ...]] | None = None
    """The two foot sets that carry alternate SLIP stances in the template's gait (card field
    ``alternating_stances``; Bolt: one leg each, a run; Solo: the diagonal pairs, a trot), read by the
    env's gait clock and stance-leg reward; None when the card names none."""
    stride_posture: np.ndarray | None = None
    """Joint angles [rad], URDF order, of the stride start (card field ``stride_posture``, joints not
    named take the nominal posture): mid-flight before a stance of the first alternating set, its
    legs tucked forward to land, the other set's trailing after its push-off; None when the card names none."""
    mass: float = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "mass", float(pin.computeTotalMass(self.model)))

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def foot_frame_ids(self) -> tuple[int, ...]:
        return tuple(self.model.getFrameId(f) for f in self.feet)

    def neutral_q(self) -> np.ndarray:
        """Free-flyer configuration at the origin with the nominal joint posture."""
        q = pin.neutral(self.model)
        q[7:] = self.nominal_posture
        return q


def _resolve_urdf(urdf: str, card_path: Path | None) -> Path:
    candidates = [Path(urdf)]
    if card_path is not None:
        candidates.append(card_path.parent / urdf)
    if not Path(urdf).is_absolute():
        candidates.append(example_robot_data_dir() / urdf)
    for c in candidates:
        if c.is_file():
            return c.resolve()
    raise RobotError(f"URDF not found: {urdf!r} (looked in: {', '.join(str(c) for c in candidates)})")


def mesh_path(uri: str, urdf_dir: Path) -> Path | None:
    """The file a URDF mesh URI names (``package://pkg/…`` found by walking up from the URDF's folder,
    then in the installed example-robot-data's share folder)."""
    if uri.startswith("package://"):
        rest = uri[len("package://"):].lstrip("/")
        share = example_robot_data_dir().parent.parent
        return next((p / rest for p in (urdf_dir, *urdf_dir.parents, share) if (p / rest).is_file()), None)
    path = Path(uri[len("file://"):] if uri.startswith("file://") else uri)
    path = path if path.is_absolute() else urdf_dir / path
    return path if path.is_file() else None


def check_urdf(path: Path) -> None:
    """RobotError naming ``path`` unless it is a URDF of a floating-base robot whose meshes all exist."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise RobotError(f"{path} is not a URDF file (not XML: {exc})") from exc
    except OSError as exc:
        raise RobotError(f"cannot read URDF {path}: {exc}") from exc
    if root.tag != "robot":
        raise RobotError(f"{path} is not a URDF file (its root element is <{root.tag}>, not <robot>)")
    children = {c.get("link") for j in root.findall("joint") for c in j.findall("child")}
    roots = [link.get("name") for link in root.findall("link") if link.get("name") not in children]
    if "world" in roots:
        raise RobotError(f"{path} has no floating base: its root link 'world' fixes it to the ground "
                         "(symslip analyses floating-base robots)")
    for mesh in root.iter("mesh"):
        uri = mesh.get("filename", "")
        if mesh_path(uri, path.parent) is None:
            raise RobotError(f"{path}: mesh file not found: {uri!r}")


def _per_joint(value, n: int, what: str) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise RobotError(f"limit {what!r} must be positive and finite, got {value!r}")
    return arr


def robot_from_card(card: dict, card_path: Path | None = None) -> Robot:
    """Build a :class:`Robot` from a card dictionary (see ``cards/*.yaml``)."""
    where = f" in {card_path}" if card_path else ""
    for key in ("name", "urdf", "feet", "r0", "n_stance_legs"):
        if key not in card:
            raise RobotError(f"robot card{where} lacks the required field {key!r}")
    urdf_path = _resolve_urdf(str(card["urdf"]), card_path)
    check_urdf(urdf_path)
    try:
        model = pin.buildModelFromUrdf(str(urdf_path), pin.JointModelFreeFlyer())
    except Exception as exc:  # pinocchio raises plain RuntimeError/ValueError
        raise RobotError(f"pinocchio cannot parse URDF {urdf_path}: {exc}") from exc
    if model.joints[1].shortname() != "JointModelFreeFlyer":
        raise RobotError(f"{urdf_path}: expected a floating-base robot")
    joint_names = tuple(model.names[j] for j in range(2, model.njoints))
    for j in range(2, model.njoints):
        if model.joints[j].nq != 1:
            kind = "continuous (an unbounded revolute joint)" if model.joints[j].nv == 1 else "not 1-DoF"
            raise RobotError(f"{urdf_path}: joint {model.names[j]!r} is {kind}; only revolute and prismatic "
                             "joints with limits are supported")
    feet = tuple(card["feet"])
    for f in feet:
        if not model.existFrame(f):
            raise RobotError(f"foot frame {f!r}{where} is not in {urdf_path}")
    n = len(joint_names)
    lim = card.get("limits", {})
    limits = Limits(
        position=_per_joint(lim.get("position", np.pi), n, "position"),
        velocity=_per_joint(lim.get("velocity", 4 * np.pi), n, "velocity"),
        torque=_per_joint(lim.get("torque", 2.7), n, "torque"),
    )
    posture = card.get("nominal_posture", {}) or {}
    unknown = set(posture) - set(joint_names)
    if unknown:
        raise RobotError(f"nominal_posture{where} names joints not in the URDF: {sorted(unknown)}")
    nominal = np.array([float(posture.get(j, 0.0)) for j in joint_names])
    stride = None
    if card.get("stride_posture") is not None:
        given = card["stride_posture"]
        if not isinstance(given, dict) or set(given) - set(joint_names):
            raise RobotError(f"stride_posture{where} must map joints of the URDF to angles, got {given!r}")
        stride = np.array([float(given.get(j, q)) for j, q in zip(joint_names, nominal)])
    r0 = float(card["r0"])
    if not r0 > 0:
        raise RobotError(f"r0{where} must be positive, got {card['r0']!r}")
    n_stance = int(card["n_stance_legs"])
    if not 1 <= n_stance <= max(1, len(feet)):
        raise RobotError(f"n_stance_legs{where} must be in 1..{max(1, len(feet))}, got {n_stance}")
    pd = None
    if "pd" in card:
        gains = card["pd"] or {}
        absent = [k for k in ("kp", "kd", "action_scale") if k not in gains]
        if absent:
            raise RobotError(f"robot card field 'pd'{where} lacks {absent} (pd: {{kp, kd, action_scale}})")
        pd = PDGains(*(_per_joint(gains[k], n, f"pd.{k}") for k in ("kp", "kd", "action_scale")))
    stances = None
    if card.get("alternating_stances") is not None:
        sets = card["alternating_stances"]
        if (not isinstance(sets, (list, tuple)) or len(sets) != 2
                or any(not isinstance(x, (list, tuple)) or len(x) != n_stance for x in sets)):
            raise RobotError(f"alternating_stances{where} must be two lists of n_stance_legs = {n_stance} feet, "
                             f"got {sets!r}")
        named = [f for x in sets for f in x]
        if sorted(named) != sorted(set(named)) or not set(named) <= set(feet):
            raise RobotError(f"alternating_stances{where} must name distinct feet of {list(feet)}, got {sets!r}")
        stances = (tuple(sets[0]), tuple(sets[1]))
    return Robot(
        name=str(card["name"]),
        urdf_path=urdf_path,
        model=model,
        joint_names=joint_names,
        feet=feet,
        limits=limits,
        r0=r0,
        n_stance_legs=n_stance,
        nominal_posture=nominal,
        speeds=tuple(float(s) for s in card.get("speeds", ())),
        card_path=card_path,
        pd=pd,
        alternating_stances=stances,
        stride_posture=stride,
    )


@lru_cache(maxsize=32)
def _load_cached(card_path: Path) -> Robot:
    with open(card_path) as fh:
        card = yaml.safe_load(fh)
    if not isinstance(card, dict):
        raise RobotError(f"robot card {card_path} is not a mapping")
    return robot_from_card(card, card_path)


def load_robot(name_or_path: str | Path) -> Robot:
    """Load a robot by card name (``"bolt"``, ``"solo"``, ...) or by a card file path."""
    s = str(name_or_path)
    if s.endswith((".yaml", ".yml")) or Path(s).suffix:
        path = Path(s)
        if not path.is_file():
            raise RobotError(f"robot card not found: {path}")
        return _load_cached(path.resolve())
    path = CARDS_DIR / f"{s.lower()}.yaml"
    if not path.is_file():
        raise RobotError(f"unknown robot {s!r}; known robots: {', '.join(known_robots())}")
    return _load_cached(path)


def robot_from_urdf(urdf: str | Path, feet: tuple[str, ...] | None = None, r0: float = 0.3) -> Robot:
    """A minimal robot for any floating-base URDF (symmetry analysis needs no card).

    Foot frames default to the link (BODY) frames whose name contains "foot" (but not "imu" or "sensor");
    none is fine for symmetry analysis (the SLIP and environment layers need them).
    """
    path = Path(urdf)
    if not path.is_file():
        raise RobotError(f"URDF not found: {path}")
    if feet is None:
        check_urdf(path)
        try:
            model = pin.buildModelFromUrdf(str(path.resolve()), pin.JointModelFreeFlyer())
        except Exception as exc:  # pinocchio raises plain RuntimeError/ValueError
            raise RobotError(f"pinocchio cannot parse URDF {path}: {exc}") from exc
        feet = tuple(f.name for f in model.frames if f.type == pin.FrameType.BODY and "foot" in f.name.lower()
                     and not any(w in f.name.lower() for w in ("imu", "sensor")))
    card = {"name": path.stem, "urdf": str(path.resolve()), "feet": list(feet), "r0": r0,
            "n_stance_legs": max(1, len(feet) // 2)}
    return robot_from_card(card)
