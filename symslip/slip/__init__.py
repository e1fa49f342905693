"""SLIP template: model, periodic running gait, control-rate reference, space-time bounds.

Depends only on scalar robot parameters (SlipParams), nothing else of symslip.
"""

from .feasibility import FeasibleGait, ForceProfile, feasible_gait, feasible_reference_params, force_profile
from .bound import DIMS, BoundCheck, ConstBound, SlipBound, make_bound
from .gait import DEFAULT_APEX_HEIGHT, NoGaitError, SlipGait, gait_speed_range, gait_summary, periodic_gait
from .model import SlipParams
from .reference import (
    DEFAULT_HORIZON_S,
    SlipReference,
    clear_reference_cache,
    reference,
    reference_cache_info,
)

__all__ = [
    "DEFAULT_APEX_HEIGHT",
    "DEFAULT_HORIZON_S",
    "DIMS",
    "FeasibleGait",
    "ForceProfile",
    "BoundCheck",
    "ConstBound",
    "NoGaitError",
    "SlipBound",
    "SlipGait",
    "SlipParams",
    "SlipReference",
    "clear_reference_cache",
    "feasible_gait",
    "feasible_reference_params",
    "force_profile",
    "gait_speed_range",
    "gait_summary",
    "make_bound",
    "periodic_gait",
    "reference",
    "reference_cache_info",
]
