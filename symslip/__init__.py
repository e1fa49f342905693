"""symslip: symmetric, SLIP-bounded reinforcement learning of legged running."""
from symslip.groups import Symmetry, robot_symmetry
from symslip.registration import ENV_IDS, register_envs
from symslip.robots import Robot, load_robot

register_envs()  # gymnasium ids ("symslip/Bolt-v0", ...) with string entry points: PyBullet loads on gym.make

__all__ = ["ENV_IDS", "Robot", "Symmetry", "load_robot", "robot_symmetry"]
__version__ = "0.1.0"
