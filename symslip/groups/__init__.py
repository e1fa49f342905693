"""Reflection groups derived from the URDF joint layout, and their escnn representations."""
from symslip.groups.layout import Field, FieldLayout
from symslip.groups.reflections import (BASE_REFLECTIONS, Reflection, Rejection, find_reflections, frame_partners,
                                       mirror_state, verify)
from symslip.groups.representations import ReflectionGroup, reflection_group, representation, signed_permutation_matrix
from symslip.groups.symmetry import PartReps, RobotSymmetry, Symmetry, analyse_robot, group_name, robot_symmetry

__all__ = ["BASE_REFLECTIONS", "Field", "FieldLayout", "PartReps", "Reflection", "ReflectionGroup", "Rejection",
           "RobotSymmetry", "Symmetry", "analyse_robot", "find_reflections", "frame_partners", "group_name", "mirror_state",
           "reflection_group", "representation", "robot_symmetry", "signed_permutation_matrix", "verify"]
