"""gymnasium + PyBullet locomotion environments bounded by a SLIP reference, carrying their symmetry."""
from symslip.envs.locomotion import LocomotionEnv
from symslip.envs.simulation import SimConfig, Simulation
from symslip.registration import ENV_IDS, register_envs

register_envs()  # also done by `import symslip`; kept for code importing symslip.envs directly


def make_env(robot: str = "bolt", speed: float = 1.05, bound: str = "slip", epsilon: float | None = None,
             max_episode_steps: int = 1000, render_mode: str | None = None, **kwargs) -> LocomotionEnv:
    """The locomotion env for any robot card (name or path) — the generic constructor."""
    return LocomotionEnv(robot=robot, speed=speed, bound=bound, epsilon=epsilon,
                         max_episode_steps=max_episode_steps, render_mode=render_mode, **kwargs)


__all__ = ["ENV_IDS", "LocomotionEnv", "SimConfig", "Simulation", "make_env"]
