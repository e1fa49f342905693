"""gymnasium ids of the symslip locomotion envs, registered by ``import symslip``.

Entry points are strings, so registering imports neither PyBullet nor the env module; ``gym.make``
does, on first use.
"""
import gymnasium as gym

ENV_IDS = {"bolt": "symslip/Bolt-v0", "solo": "symslip/Solo-v0"}
DEFAULT_SPEEDS = {"bolt": 1.05, "solo": 0.60}


def register_envs() -> None:
    """Register every id of :data:`ENV_IDS` (idempotent)."""
    for robot, env_id in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(env_id, entry_point="symslip.envs.locomotion:LocomotionEnv",
                         kwargs={"robot": robot, "speed": DEFAULT_SPEEDS[robot]})
