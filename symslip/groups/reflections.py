"""Reflection symmetries of a floating-base robot, derived from its URDF and then verified.

For a reflection ``R`` of the base frame, a URDF is symmetric when every actuated joint ``j`` has a
partner ``p(j)`` whose zero-configuration placement is the mirror of ``j``'s and whose axis is
``± det(R)·R·a_j`` (a revolute axis is a pseudo-vector; a prismatic one a vector). This gives a
signed permutation on joint space, ``(g·q)[perm[i]] = sign[i]·q[i]``. A kinematic match is only a
*candidate*: it is accepted when, for random states, mirrored forward kinematics of every frame,
every body's centre of mass and world inertia, the total CoM and the centroidal momentum agree
with the mirror image to ``tol``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from symslip.robots import Robot

BASE_REFLECTIONS: dict[str, np.ndarray] = {
    "sagittal": np.diag([1.0, -1.0, 1.0]),  # left <-> right (y -> -y)
    "transversal": np.diag([-1.0, 1.0, 1.0]),  # front <-> back (x -> -x)
}


@dataclass(frozen=True)
class Reflection:
    """A verified reflection: base matrix ``R`` and its action on joints and feet."""

    name: str
    R: np.ndarray
    perm: np.ndarray  # (g·q)[perm[i]] = sign[i] * q[i]
    sign: np.ndarray
    feet_perm: np.ndarray  # (g·c)[feet_perm[i]] = c[i]
    residual: float
    residuals: dict[str, float]


@dataclass(frozen=True)
class Rejection:
    """A candidate reflection that failed, with the reason (and residuals if it got that far)."""

    name: str
    reason: str
    residual: float | None = None
    residuals: dict[str, float] | None = None


def _joint_axes(model: pin.Model) -> dict[int, tuple[np.ndarray, bool]]:
    """World axis at q = 0 of every 1-DoF joint and whether it is revolute, from its motion subspace
    (the joint's own Jacobian column: angular part for revolute, linear part for prismatic)."""
    data = model.createData()
    q = pin.neutral(model)
    pin.computeJointJacobians(model, data, q)
    out = {}
    for j in range(2, model.njoints):
        S = pin.getJointJacobian(model, data, j, pin.ReferenceFrame.LOCAL)[:, model.joints[j].idx_v]
        lin, ang = S[:3], S[3:]
        revolute = bool(np.linalg.norm(ang) > 1e-9)
        if revolute and np.linalg.norm(lin) > 1e-9:
            raise ValueError(f"joint {model.names[j]!r} is neither revolute nor prismatic")
        axis = ang if revolute else lin
        out[j] = (data.oMi[j].rotation @ axis / np.linalg.norm(axis), revolute)
    return out


def candidate_joint_map(model: pin.Model, R: np.ndarray, tol: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Signed permutation of actuated joints induced by ``R`` at the zero configuration.

    Raises ``ValueError`` naming the first joint that has no mirror partner.
    """
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    joints = range(2, model.njoints)
    pos = {j: data.oMi[j].translation.copy() for j in joints}
    axes = _joint_axes(model)
    det = np.linalg.det(R)
    n = model.njoints - 2
    perm, sign = np.empty(n, dtype=int), np.empty(n)
    for j in joints:
        a, revolute = axes[j]
        target_axis = (det if revolute else 1.0) * (R @ a)
        found = None
        for p in joints:
            if np.linalg.norm(pos[p] - R @ pos[j]) > tol or axes[p][1] != revolute:
                continue
            dot = float(axes[p][0] @ target_axis)
            if abs(abs(dot) - 1.0) < tol:
                found = (p, float(np.sign(dot)))
                break
        if found is None:
            raise ValueError(f"joint {model.names[j]!r} has no mirror partner")
        perm[j - 2], sign[j - 2] = found[0] - 2, found[1]
    parent = [model.parents[j] - 2 for j in joints]  # index among actuated joints; < 0 is the base
    for i in range(n):
        pi, ppi = parent[i], parent[perm[i]]
        if (pi < 0) != (ppi < 0) or (pi >= 0 and perm[pi] != ppi):
            raise ValueError(f"joint {model.names[i + 2]!r} and its mirror {model.names[perm[i] + 2]!r} "
                             "hang from non-mirrored parents")
    if not np.array_equal(perm[perm], np.arange(n)) or not np.all(sign * sign[perm] == 1):
        raise ValueError("the joint map is not an involution")
    return perm, sign


def mirror_state(model: pin.Model, R: np.ndarray, perm: np.ndarray, sign: np.ndarray,
                 q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mirror a free-flyer state: base p → R p, R_B → R R_B R, local base twist (R v, det R · R ω), joints signed-permuted."""
    det = np.linalg.det(R)
    qm, vm = q.copy(), v.copy()
    qm[:3] = R @ q[:3]
    RB = pin.Quaternion(q[3:7]).toRotationMatrix()
    qm[3:7] = pin.Quaternion(R @ RB @ R).coeffs()
    qm[7 + perm] = sign * q[7:]
    vm[:3] = R @ v[:3]
    vm[3:6] = det * (R @ v[3:6])
    vm[6 + perm] = sign * v[6:]
    return qm, vm


def _rigidly_attached(model: pin.Model, f: int) -> bool:
    """Whether frame f hangs from its joint's link through fixed joints (sensors, feet, adapters)."""
    frame = model.frames[f]
    return frame.type == pin.FrameType.FIXED_JOINT or (
        frame.type == pin.FrameType.BODY and model.frames[frame.previousFrame].type == pin.FrameType.FIXED_JOINT)


def frame_partners(model: pin.Model, perm: np.ndarray, R: np.ndarray, tol: float) -> np.ndarray:
    """Partner of every frame: same-type frame on the partner joint with the mirrored zero placement.

    Joint frames and the links they move must have a partner (else ValueError). A rigidly
    attached frame (sensor, adapter) without one gets −1: it carries no degree of freedom, and its
    mass, merged into its link by pinocchio, is checked through the body inertias.
    """
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    jmap = np.r_[0, 1, perm + 2]  # joint index -> partner joint index (universe, base fixed)
    out = np.empty(len(model.frames), dtype=int)
    for f, frame in enumerate(model.frames):
        target = R @ data.oMf[f].translation
        best, best_d = -1, np.inf
        for h, other in enumerate(model.frames):
            if other.parent != jmap[frame.parent] or other.type != frame.type:
                continue
            d = np.linalg.norm(data.oMf[h].translation - target)
            if d < best_d:
                best, best_d = h, d
        if best < 0 or best_d > tol:
            if _rigidly_attached(model, f):
                out[f] = -1
                continue
            raise ValueError(f"frame {frame.name!r} has no mirror image (nearest {best_d:.3g} m away)")
        out[f] = best
    return out


def verify(model: pin.Model, R: np.ndarray, perm: np.ndarray, sign: np.ndarray,
           n_samples: int = 16, seed: int = 0) -> dict[str, float]:
    """Relative residuals of the mirror laws for random states (all zero for a true symmetry).

    Keys: ``frames`` (FK of every frame), ``body_com`` (each body's CoM), ``com`` (total CoM) — in
    units of the robot's size (largest frame distance from the base at q = 0); ``body_inertia``
    (each body's mass over the total mass, and world inertia over the robot's largest composite
    principal inertia); ``momentum`` (centroidal momentum h_G = [l; k], l → R l, k → det(R) R k,
    over |h_G|). URDFs carry CAD noise at the 1e-5 level, so tolerances near 1e-3 are sensible.
    """
    rng = np.random.default_rng(seed)
    det = np.linalg.det(R)
    frames = frame_partners(model, perm, R, tol=1e-6)
    bodies = np.array([0, 1] + [perm[j - 2] + 2 for j in range(2, model.njoints)])
    d, dm = model.createData(), model.createData()
    res = dict(frames=0.0, body_com=0.0, body_inertia=0.0, com=0.0, momentum=0.0)
    masses = np.array([model.inertias[j].mass for j in range(model.njoints)])
    pin.framesForwardKinematics(model, d, pin.neutral(model))
    pin.ccrba(model, d, pin.neutral(model), np.zeros(model.nv))
    size = max(float(np.max([np.linalg.norm(f.translation) for f in d.oMf])), 1e-9)
    inertia_scale = float(np.max(np.linalg.eigvalsh(d.Ig.inertia)))
    res["body_inertia"] = float(np.max(np.abs(masses - masses[bodies]))) / float(np.sum(masses))
    for _ in range(n_samples):
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        q[7:] = rng.uniform(-np.pi, np.pi, model.nq - 7)
        v = rng.normal(size=model.nv)
        qm, vm = mirror_state(model, R, perm, sign, q, v)
        for dd, qq, vv in ((d, q, v), (dm, qm, vm)):
            pin.forwardKinematics(model, dd, qq, vv)
            pin.updateFramePlacements(model, dd)
            pin.centerOfMass(model, dd, qq, vv)
            pin.computeCentroidalMomentum(model, dd, qq, vv)
        matched = [f for f in range(len(model.frames)) if frames[f] >= 0]
        p = np.array([d.oMf[f].translation for f in matched])
        pm = np.array([dm.oMf[int(frames[f])].translation for f in matched])
        res["frames"] = max(res["frames"], float(np.max(np.abs(p @ R.T - pm))) / size)
        for j in range(1, model.njoints):
            b = int(bodies[j])
            c = d.oMi[j].act(model.inertias[j].lever)
            cm = dm.oMi[b].act(model.inertias[b].lever)
            res["body_com"] = max(res["body_com"], float(np.max(np.abs(R @ c - cm))) / size)
            Iw = d.oMi[j].rotation @ model.inertias[j].inertia @ d.oMi[j].rotation.T
            Iwm = dm.oMi[b].rotation @ model.inertias[b].inertia @ dm.oMi[b].rotation.T
            res["body_inertia"] = max(res["body_inertia"], float(np.max(np.abs(R @ Iw @ R - Iwm))) / inertia_scale)
        res["com"] = max(res["com"], float(np.max(np.abs(R @ d.com[0] - dm.com[0]))) / size)
        l, k = d.hg.linear, d.hg.angular
        lm, km = dm.hg.linear, dm.hg.angular
        scale = max(1.0, float(np.linalg.norm(d.hg.vector)))
        res["momentum"] = max(res["momentum"], float(np.max(np.abs(np.r_[R @ l - lm, det * R @ k - km]))) / scale)
    return res


def _feet_perm(robot: Robot, perm: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Permutation of the feet induced by the frame partners: (g·c)[out[i]] = c[i]."""
    partners = frame_partners(robot.model, perm, R, tol=1e-6)
    ids = list(robot.foot_frame_ids)
    images = [int(partners[f]) for f in ids]
    if any(h not in ids for h in images):
        raise ValueError("feet do not map onto feet")
    return np.array([ids.index(h) for h in images], dtype=int)


def find_reflections(robot: Robot, tol: float = 1e-3, n_samples: int = 16
                     ) -> tuple[list[Reflection], list[Rejection]]:
    """Derive and verify every base reflection of ``robot``; return (accepted, rejected).

    A candidate is accepted when every relative residual of :func:`verify` is below ``tol``.
    """
    accepted: list[Reflection] = []
    rejected: list[Rejection] = []
    for name, R in BASE_REFLECTIONS.items():
        try:
            perm, sign = candidate_joint_map(robot.model, R, tol=1e-6)
            residuals = verify(robot.model, R, perm, sign, n_samples=n_samples)
        except ValueError as exc:
            rejected.append(Rejection(name, f"kinematic mismatch: {exc}"))
            continue
        worst = max(residuals, key=residuals.get)
        residual = residuals[worst]
        if residual > tol:
            rejected.append(Rejection(
                name, f"joint placements match but {worst} do not mirror (residual {residual:.3g})",
                residual, residuals))
            continue
        try:
            feet = _feet_perm(robot, perm, R)
        except ValueError as exc:
            rejected.append(Rejection(name, str(exc), residual, residuals))
            continue
        accepted.append(Reflection(name, R, perm, sign, feet, residual, residuals))
    return accepted, rejected
