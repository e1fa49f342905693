"""symslip: symmetric, SLIP-bounded reinforcement learning of legged running.

``import symslip`` registers the gymnasium ids and nothing heavier: the exports below are imported on
first use (``from symslip import Symmetry`` works as usual), so the command line starts fast.
"""
from __future__ import annotations

from symslip.lazy import lazy_getattr
from symslip.registration import ENV_IDS, register_envs

_EXPORTS = {
    "Robot": "symslip.robots",
    "load_robot": "symslip.robots",
    "Symmetry": "symslip.groups",
    "robot_symmetry": "symslip.groups",
}

register_envs()  # gymnasium ids ("symslip/Bolt-v0", ...) with string entry points: PyBullet loads on gym.make

__all__ = ["ENV_IDS", "Robot", "Symmetry", "load_robot", "register_envs", "robot_symmetry"]
__version__ = "0.17.0"


__getattr__ = lazy_getattr(__name__, _EXPORTS)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
