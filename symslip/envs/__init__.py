"""gymnasium + PyBullet locomotion environments bounded by a SLIP reference, carrying their symmetry."""
import gymnasium as gym

from symslip.envs.locomotion import LocomotionEnv
from symslip.envs.simulation import SimConfig, Simulation

ENV_IDS = {"bolt": "symslip/Bolt-v0", "solo": "symslip/Solo-v0"}

for _robot, _id in ENV_IDS.items():
    if _id not in gym.registry:
        gym.register(_id, entry_point="symslip.envs.locomotion:LocomotionEnv",
                     kwargs={"robot": _robot, "speed": {"bolt": 1.05, "solo": 0.60}[_robot]})


def make_env(robot: str = "bolt", speed: float = 1.05, bound: str = "slip", epsilon: float | None = None,
             max_episode_steps: int = 1000, render_mode: str | None = None, **kwargs) -> LocomotionEnv:
    """The locomotion env for any robot card (name or path) — the generic constructor."""
    return LocomotionEnv(robot=robot, speed=speed, bound=bound, epsilon=epsilon,
                         max_episode_steps=max_episode_steps, render_mode=render_mode, **kwargs)


__all__ = ["ENV_IDS", "LocomotionEnv", "SimConfig", "Simulation", "make_env"]
