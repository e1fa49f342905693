"""Presets: named whole configurations. ``paper`` is the paper's exact setup (SACConfig's defaults);
``default`` is the best combination measured with ``experiments/time_to_run.py`` and the gait
instrument (README), with per-robot additions where the best measured differs between robots
(``ROBOT_PRESETS``): with the SLIP bound Solo trots and Bolt runs on alternating legs.
``session23`` is ``default`` as it was in sessions 13–23 (Bolt's batch 256, not 128);
``session12`` is ``default`` as it was in session 12, with `sac_update` (the actor step after the
critic step) and lr 3e-4; ``gait`` is session 11's, before the leg reward's lateral term joined it
(the name sessions 9–10 trained Bolt's running seeds with); ``hop`` is ``default`` as it was before
Bolt's running levers joined it (Bolt hops; the time-to-run table's earlier Bolt rows). These three
keep session 12's update and step size, and Bolt's batch of 256."""
from __future__ import annotations

from symslip.sac.config import SACConfig

PRESETS: dict[str, dict] = {
    "paper": {},
    "default": {
        "symmetry": "equivariant",
        "action": "pd", "observation": "joint_velocity", "start": "flight", "exploration": "pink",
        "n_envs": 8, "utd_ratio": 0.25, "n_step": 3, "critic_norm": "layer",
        "epsilon_start": 1.5, "curriculum_steps": 100_000,
        "eval_interval": 5_000,
        "threads": 0,  # every core the process may use: 1.16x end to end on this 2-core machine, same numbers
        # session 13: every loss at the update's starting parameters, the actor step on the second core;
        # a 3x larger step size (Bolt seed 0: 1 000 at 170k env steps against 260k)
        "update": "simultaneous", "lr": 1e-3,
    },
}
_TROT = {"clock": "legs", "stance_bound": True}
_RUN = {**_TROT, "reference": "feasible", "leg_reward": 0.5, "leg_clearance": 0.03, "swing_reward": 0.5}
_RUN_LATERAL = {**_RUN, "leg_lateral": True}
ROBOT_PRESETS: dict[str, dict[tuple[str, str], dict]] = {
    # Solo trots with the gait clock and the stance bound (the card's diagonal pairs alternating in
    # the SLIP stances; without SLIP there is no stance to keep them to). Bolt's one leg cannot carry
    # the paper's SLIP stance (1.77 m·g asked for the whole stance, 1.65 available), so Bolt runs on
    # the feasible SLIP member, with rewards for the leg that carries the stance (its foot landing
    # under the CoM, as the planar SLIP's does: leg_lateral) and the swinging one.
    # Bolt with SLIP since session 24: batches of 128 (1.23x the env steps/s end to end; Bolt's env
    # steps to running about the same). Solo kept 256: with 128 its seeds 0-2 took 15-50k more env steps.
    "default": {("solo", "slip"): _TROT, ("bolt", "slip"): {**_RUN_LATERAL, "batch_size": 128}},
    "gait": {("solo", "slip"): _TROT, ("bolt", "slip"): _RUN},
    "hop": {("solo", "slip"): _TROT},
}
"""Fields a preset adds for one (robot card name, bound) on top of ``PRESETS``; deviations from the paper."""
PRESETS["session12"] = {**PRESETS["default"], "update": "sequential", "lr": 3e-4}
PRESETS["session23"] = PRESETS["default"]
ROBOT_PRESETS["session23"] = {**ROBOT_PRESETS["default"], ("bolt", "slip"): _RUN_LATERAL}
ROBOT_PRESETS["session12"] = ROBOT_PRESETS["session23"]
PRESETS["gait"] = PRESETS["hop"] = PRESETS["session12"]
DEFAULT_PRESET = "default"


def preset_config(name: str = DEFAULT_PRESET, **fields) -> SACConfig:
    """The SACConfig of preset ``name`` for ``fields["robot"]`` and ``fields["bound"]`` (default Bolt,
    SLIP) with ``fields`` changed on top (ValueError listing the presets)."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; valid presets: {', '.join(map(repr, PRESETS))}")
    key = (fields.get("robot", SACConfig.robot), fields.get("bound", SACConfig.bound))
    return SACConfig.from_dict({**PRESETS[name], **ROBOT_PRESETS.get(name, {}).get(key, {}), "preset": name,
                                **fields})
