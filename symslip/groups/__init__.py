"""Reflection groups derived from the URDF joint layout, and their escnn representations."""
from symslip.groups.layout import Field, FieldLayout
from symslip.groups.reflections import (APPROXIMATE, BASE_REFLECTIONS, EXACT, REJECTED, Reflection, Rejection, classify,
                                       find_reflections, frame_partners, mirror_state, verify)
from symslip.groups.representations import (ReflectionGroup, abstract_group, finite_group, reflection_group, representation,
                                            signed_permutation_matrix)
from symslip.groups.symmetry import PartReps, RobotSymmetry, Symmetry, analyse_robot, group_name, robot_symmetry

__all__ = ["APPROXIMATE", "BASE_REFLECTIONS", "EXACT", "Field", "FieldLayout", "PartReps", "REJECTED", "Reflection",
           "ReflectionGroup", "Rejection", "RobotSymmetry", "Symmetry", "abstract_group", "analyse_robot", "classify",
           "find_reflections", "finite_group", "frame_partners", "group_name", "mirror_state", "reflection_group",
           "representation", "robot_symmetry", "signed_permutation_matrix", "verify"]
