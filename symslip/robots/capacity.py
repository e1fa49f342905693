"""Force capacity of one leg: the largest ground reaction force its motors can hold statically.

For a foot at sagittal-plane distance L from the hip (the leg's first joint whose axis is the
base's lateral y axis), at leg angle θ from the vertical (foot at hip + L·(sin θ, ·, −cos θ),
base upright at the origin), the joints hold a ground force F = f·d at the foot when
|(Jᵀ d)_i|·f ≤ τ_max,i for every joint i of the leg (J: the foot's 3×n translation Jacobian of
that leg's joints in the world frame; leg gravity and inertia are neglected). So

    f_max(L) = min_i τ_max,i / |(Jᵀ d)_i|,

for d along the leg (the SLIP spring direction (sin θ, 0, −cos θ)) and for d vertical. The two
sagittal joints are placed by inverse kinematics from the card's nominal posture (the nominal
knee branch), every other leg joint stays at its nominal angle. The result is the weakest leg's.
With the foot under the hip (θ = 0, the default) both directions coincide. For a hip-pitch +
knee leg the hip holds no torque for a force along the hip→foot line, so the knee limits it:
f = τ_knee/(distance of the knee from that line), which grows without bound as the leg
straightens and falls as it bends; a hip abduction joint adds a lateral-offset limit.
"""
from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pinocchio as pin

from .robot import Robot, RobotError

__all__ = ["LegCapacity", "leg_capacity"]

_LATERAL = np.array([0.0, 1.0, 0.0])
_N_LENGTHS = 61
_MIN_FRACTION, _MAX_FRACTION = 0.4, 0.995  # of the leg's full reach, the swept lengths


@dataclass(frozen=True, eq=False)
class LegCapacity:
    """Largest ground force one leg holds [N] against its hip-to-foot length [m].

    ``lengths`` (increasing) and ``axial`` (along the leg), ``vertical`` (vertical force), both
    the minimum over the robot's legs; ``angle`` the leg angle θ [rad] of the sweep; ``weight``
    m·g [N] of the whole robot. Calling it interpolates the axial capacity linearly (per stance
    leg: a SLIP with n stance legs has n of them) and raises ValueError outside the swept lengths.
    """

    robot: str
    angle: float
    lengths: np.ndarray
    axial: np.ndarray
    vertical: np.ndarray
    weight: float

    def __call__(self, length: np.ndarray | float) -> np.ndarray:
        length = np.asarray(length, dtype=float)
        lo, hi = self.lengths[0], self.lengths[-1]
        if np.any(~np.isfinite(length)) or np.any(length < lo) or np.any(length > hi):
            raise ValueError(
                f"{self.robot} leg capacity is known for hip-to-foot lengths {lo:.4g}…{hi:.4g} m, "
                f"asked for {float(np.nanmin(length)):.4g}…{float(np.nanmax(length)):.4g} m"
            )
        return np.interp(length, self.lengths, self.axial)

    def digest(self) -> str:
        """A hash of what this capacity returns (robot, angle, swept lengths and axial forces)."""
        h = hashlib.sha256(f"{self.robot}:{self.angle!r}".encode())
        for a in (self.lengths, self.axial):
            h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
        return h.hexdigest()


@dataclass(frozen=True)
class _Leg:
    foot: int  # frame id
    joints: list[int]  # pinocchio joint ids from the base to the foot
    sagittal: list[int]  # the two joints about the lateral axis: hip, knee
    hip: np.ndarray  # hip joint origin at the nominal posture (base frame)
    reach: float  # thigh + shank length in the sagittal plane [m]


def _leg(robot: Robot, foot: str) -> _Leg:
    model = robot.model
    data = model.createData()
    frame = model.getFrameId(foot)
    joints = [j for j in model.supports[model.frames[frame].parent] if j >= 2]
    q = robot.neutral_q()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)

    def world_axis(j: int) -> np.ndarray:
        return pin.getJointJacobian(model, data, j, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[3:, model.joints[j].idx_v]

    sagittal = [j for j in joints if abs(abs(float(world_axis(j) @ _LATERAL)) - 1.0) < 1e-9]
    if len(sagittal) != 2:
        raise RobotError(
            f"{robot.name}: the leg of {foot!r} has {len(sagittal)} joints about the lateral axis "
            f"({[model.names[j] for j in joints]}); the capacity sweep needs exactly two (hip and knee)"
        )
    hip, knee = (data.oMi[j].translation.copy() for j in sagittal)
    shank = data.oMf[frame].translation - knee
    reach = float(np.linalg.norm((knee - hip)[[0, 2]]) + np.linalg.norm(shank[[0, 2]]))
    return _Leg(frame, joints, sagittal, hip, reach)


def _sweep_leg(robot: Robot, leg: _Leg, angle: float, lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(axial, vertical) capacity of one leg at the sagittal hip-to-foot ``lengths``."""
    model = robot.model
    data = model.createData()
    q = robot.neutral_q()
    v_leg = [model.joints[j].idx_v for j in leg.joints]
    v_sag = [model.joints[j].idx_v for j in leg.sagittal]
    q_sag = [model.joints[j].idx_q for j in leg.sagittal]
    direction = np.array([math.sin(angle), 0.0, -math.cos(angle)])
    torque = robot.limits.torque[[j - 2 for j in leg.joints]]
    axial, vertical = np.empty_like(lengths), np.empty_like(lengths)
    # continuation from the nominal posture, longest first: the knee keeps its nominal branch
    for i in np.argsort(-lengths):
        target = leg.hip[[0, 2]] + lengths[i] * direction[[0, 2]]
        for _ in range(50):
            err = target - _foot(model, data, q, leg.foot)[[0, 2]]
            if np.linalg.norm(err) < 1e-12:
                break
            J = _jacobian(model, data, q, leg.foot)[np.ix_([0, 2], v_sag)]
            q[q_sag] += np.linalg.lstsq(J, err, rcond=None)[0]
        else:
            raise RobotError(f"{robot.name}: no leg posture puts {model.frames[leg.foot].name!r} "
                             f"{lengths[i]:.4g} m from the hip")
        J = _jacobian(model, data, q, leg.foot)[:, v_leg]
        axial[i] = _max_force(J, direction, torque)
        vertical[i] = _max_force(J, np.array([0.0, 0.0, 1.0]), torque)
    return axial, vertical


def _foot(model: pin.Model, data: pin.Data, q: np.ndarray, frame: int) -> np.ndarray:
    pin.forwardKinematics(model, data, q)
    return pin.updateFramePlacement(model, data, frame).translation.copy()


def _jacobian(model: pin.Model, data: pin.Data, q: np.ndarray, frame: int) -> np.ndarray:
    return pin.computeFrameJacobian(model, data, q, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]


def _max_force(J: np.ndarray, direction: np.ndarray, torque: np.ndarray) -> float:
    """Largest f with |Jᵀ (f·d)| ≤ τ_max per joint."""
    lever = np.abs(J.T @ direction)
    with np.errstate(divide="ignore"):
        return float(np.min(np.where(lever > 0.0, torque / lever, np.inf)))


@lru_cache(maxsize=16)
def _cached(robot: Robot, angle: float) -> LegCapacity:
    return _capacity(robot, angle, None)


def _capacity(robot: Robot, angle: float, lengths: np.ndarray | None) -> LegCapacity:
    if not robot.feet:
        raise RobotError(f"{robot.name}: the card names no feet, so no leg capacity")
    legs = [_leg(robot, foot) for foot in robot.feet]
    if lengths is None:
        lengths = np.linspace(_MIN_FRACTION, _MAX_FRACTION, _N_LENGTHS) * min(leg.reach for leg in legs)
    sweeps = [_sweep_leg(robot, leg, angle, lengths) for leg in legs]
    arrays = (lengths.copy(), *(np.min([s[k] for s in sweeps], axis=0) for k in (0, 1)))
    for a in arrays:
        a.flags.writeable = False
    return LegCapacity(robot.name, angle, *arrays, weight=robot.mass * 9.81)


def leg_capacity(robot: Robot, *, angle: float = 0.0, lengths: np.ndarray | None = None) -> LegCapacity:
    """Capacity of the robot's weakest leg (see the module docstring); cached for default lengths.

    ``angle``: leg angle θ [rad] from the vertical (0: foot under the hip). ``lengths``:
    sagittal hip-to-foot lengths [m] (increasing); default 61 from 40 % to 99.5 % of the reach.
    """
    angle = float(angle)
    if not (math.isfinite(angle) and abs(angle) < math.pi / 2):
        raise ValueError(f"leg angle must be finite and within ±π/2 rad of the vertical, got {angle!r}")
    if lengths is None:
        return _cached(robot, angle)
    lengths = np.asarray(lengths, dtype=float)
    if lengths.ndim != 1 or lengths.size < 2 or np.any(np.diff(lengths) <= 0) or np.any(lengths <= 0):
        raise ValueError("lengths must be a 1-D increasing array of positive hip-to-foot lengths [m]")
    return _capacity(robot, angle, lengths)
