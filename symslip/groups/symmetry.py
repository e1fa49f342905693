"""The symmetry of a robot's locomotion MDP: group, part representations, obs/action layouts.

Actions of a reflection R with joint map (perm, sign) (DESIGN.md, "Groups"):

==========================  ==============================================
q, q̇, τ (= action)          signed permutation
6D base rotation R_B        R_B → R·R_B·R (entry (i, j) × R_ii R_jj)
h_G = [l; k] (base frame)   l → R·l, k → det(R)·R·k
z_G, cos φ, sin φ           invariant
ẋ_des − ẋ_G                 × R_xx (flips under the transversal reflection)
foot contacts               permutation of feet
policy std                  |action representation|
==========================  ==============================================
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from escnn import group as eg

from symslip.groups.layout import Field, FieldLayout
from symslip.groups.reflections import Reflection, Rejection, find_reflections
from symslip.groups.representations import ReflectionGroup, reflection_group, representation, signed_permutation_matrix
from symslip.robots import Robot


class PartReps:
    """escnn representations of every physical quantity of a robot, from its reflection group."""

    def __init__(self, group: ReflectionGroup, n_joints: int, n_feet: int):
        self.group, self.n_joints, self.n_feet = group, n_joints, n_feet
        els = group.elements
        Rs = [group.base_matrix(g) for g in els]
        joints = [signed_permutation_matrix(*group.joint_map(g, n_joints)) for g in els]
        feet = [signed_permutation_matrix(group.feet_map(g, n_feet), np.ones(n_feet)) for g in els]
        rot6d = [np.diag([R[i, i] * R[j, j] for j in (0, 1) for i in (0, 1, 2)]) for R in Rs]
        momentum = [np.block([[R, np.zeros((3, 3))], [np.zeros((3, 3)), np.linalg.det(R) * R]]) for R in Rs]
        rep = lambda ms, name: representation(group, ms, name)  # noqa: E731
        self.joints = rep(joints, "joints")
        self.joints_abs = rep([np.abs(M) for M in joints], "|joints|")
        self.feet = rep(feet, "feet") if n_feet else None
        self.rotation6d = rep(rot6d, "rotation6d")
        self.momentum = rep(momentum, "momentum")
        self.forward = rep([R[:1, :1] for R in Rs], "forward")
        self.position = rep(Rs, "vector3")

    def invariant(self, size: int = 1) -> eg.Representation:
        return representation(self.group, [np.eye(size)] * self.group.order, f"trivial{size}")


class Symmetry:
    """What a trainer needs to mirror data: group, elements, ρ_S, ρ_A, |ρ_A| and mirror maps.

    ``g`` may be an escnn element, an element index or a name (``"sagittal"``).
    """

    def __init__(self, group: ReflectionGroup, obs: FieldLayout, action: FieldLayout,
                 rejected: tuple[Rejection, ...] = ()):
        self.reflections, self.obs_layout, self.action_layout = group, obs, action
        self.std_layout = action.abs("std")
        self.rejected = rejected

    @property
    def group(self) -> eg.Group:
        return self.reflections.group

    @property
    def elements(self) -> list[eg.GroupElement]:
        return list(self.reflections.elements)

    @property
    def element_names(self) -> list[str]:
        return list(self.reflections.names)

    @property
    def obs_rep(self) -> eg.Representation:
        return self.obs_layout.representation

    @property
    def action_rep(self) -> eg.Representation:
        return self.action_layout.representation

    @property
    def std_rep(self) -> eg.Representation:
        return self.std_layout.representation

    def obs_matrix(self, g) -> np.ndarray:
        return self.obs_layout.matrix(g)

    def action_matrix(self, g) -> np.ndarray:
        return self.action_layout.matrix(g)

    def std_matrix(self, g) -> np.ndarray:
        return self.std_layout.matrix(g)

    def mirror_obs(self, obs, g):
        return self.obs_layout.mirror(obs, g)

    def mirror_action(self, action, g):
        return self.action_layout.mirror(action, g)

    def mirror_std(self, std, g):
        return self.std_layout.mirror(std, g)

    def flips_forward(self, g) -> bool:
        """Whether g reverses the forward direction (then the mirrored task runs at −speed)."""
        return bool(self.reflections.base_matrix(g)[0, 0] < 0)

    @property
    def name(self) -> str:
        return group_name(self.reflections)


def group_name(group: ReflectionGroup) -> str:
    return {1: "trivial", 2: "C2", 4: "K4"}[group.order]


@dataclass(frozen=True, eq=False)
class RobotSymmetry:
    """A robot's verified reflections, their group and the part representations."""

    robot: Robot
    accepted: tuple[Reflection, ...]
    rejected: tuple[Rejection, ...]
    group: ReflectionGroup
    parts: PartReps

    def locomotion_layout(self) -> FieldLayout:
        """The observation of DESIGN.md: [h_G, z_G, R_B(6D), q, cos φ, sin φ, ẋ_des − ẋ_G, contacts]."""
        p = self.parts
        fields = [Field("h_G", p.momentum), Field("z_G", p.invariant(1)), Field("R_B", p.rotation6d),
                  Field("q", p.joints), Field("phase", p.invariant(2)), Field("xdot_error", p.forward)]
        if p.feet is not None:
            fields.append(Field("contacts", p.feet))
        return FieldLayout(self.group, fields, "obs")

    def action_layout(self) -> FieldLayout:
        return FieldLayout(self.group, [Field("tau", self.parts.joints)], "action")

    def symmetry(self) -> Symmetry:
        return Symmetry(self.group, self.locomotion_layout(), self.action_layout(), self.rejected)


@lru_cache(maxsize=16)
def _analyse(robot: Robot, tol: float) -> RobotSymmetry:
    accepted, rejected = find_reflections(robot, tol=tol)
    group = reflection_group(accepted)
    return RobotSymmetry(robot, tuple(accepted), tuple(rejected), group, PartReps(group, robot.n_joints, len(robot.feet)))


def analyse_robot(robot: Robot, tol: float = 1e-3) -> RobotSymmetry:
    """Derive, verify and group the reflections of ``robot`` (cached per robot)."""
    return _analyse(robot, tol)


def robot_symmetry(robot: Robot, tol: float = 1e-3) -> Symmetry:
    """The locomotion-MDP :class:`Symmetry` of ``robot``."""
    return analyse_robot(robot, tol).symmetry()
