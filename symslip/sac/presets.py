"""Presets: named whole configurations. ``paper`` is the paper's exact setup (SACConfig's defaults);
``default`` is the best combination measured with ``experiments/time_to_run.py`` (README table),
with per-robot additions where the best measured differs between robots (``ROBOT_PRESETS``);
``gait`` is ``default`` plus the levers under which Bolt runs on alternating legs (the feasible SLIP
member, the gait clock, the stance bound, the reward for the leg that carries the stance and the one
for the swinging leg; README, Gaits)."""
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
    },
}
PRESETS["gait"] = dict(PRESETS["default"])  # default + the levers under which Bolt runs (README, Gaits)
_TROT = {"clock": "legs", "stance_bound": True}
ROBOT_PRESETS: dict[str, dict[tuple[str, str], dict]] = {
    # Solo trots with the gait clock and the stance bound (the card's diagonal pairs alternating in
    # the SLIP stances; without SLIP there is no stance to keep them to). Bolt's one leg cannot carry
    # the paper's SLIP stance (1.77 m·g asked for the whole stance, 1.65 available), so in `default`
    # Bolt keeps the hop; `gait` puts it on the feasible SLIP member, where it runs.
    "default": {("solo", "slip"): _TROT},
    "gait": {("solo", "slip"): _TROT,
             ("bolt", "slip"): {**_TROT, "leg_reward": 0.5, "leg_clearance": 0.03, "swing_reward": 0.5,
                                "reference": "feasible"}},
}
"""Fields a preset adds for one (robot card name, bound) on top of ``PRESETS``; deviations from the paper."""
DEFAULT_PRESET = "default"


def preset_config(name: str = DEFAULT_PRESET, **fields) -> SACConfig:
    """The SACConfig of preset ``name`` for ``fields["robot"]`` and ``fields["bound"]`` (default Bolt,
    SLIP) with ``fields`` changed on top (ValueError listing the presets)."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; valid presets: {', '.join(map(repr, PRESETS))}")
    key = (fields.get("robot", SACConfig.robot), fields.get("bound", SACConfig.bound))
    return SACConfig.from_dict({**PRESETS[name], **ROBOT_PRESETS.get(name, {}).get(key, {}), "preset": name,
                                **fields})
