"""symslip: symmetric, SLIP-bounded reinforcement learning of legged running."""
from symslip.groups import Symmetry, robot_symmetry
from symslip.robots import Robot, load_robot

__all__ = ["Robot", "Symmetry", "load_robot", "robot_symmetry"]
__version__ = "0.1.0"
