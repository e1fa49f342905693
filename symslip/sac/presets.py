"""Presets: named whole configurations. ``paper`` is the paper's exact setup (SACConfig's defaults);
``default`` is the best combination measured with ``experiments/time_to_run.py`` (README table),
with per-robot additions where the best measured differs between robots (``ROBOT_PRESETS``)."""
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
ROBOT_PRESETS: dict[str, dict[str, dict]] = {
    # Solo trots with the gait clock and the stance bound (the card's diagonal pairs alternating);
    # Bolt's one leg cannot carry the paper's SLIP stance (2.03x its force), so Bolt keeps the hop.
    "default": {"solo": {"clock": "legs", "stance_bound": True}},
}
"""Fields a preset adds for one robot (card name) on top of ``PRESETS``; deviations from the paper."""
DEFAULT_PRESET = "default"


def preset_config(name: str = DEFAULT_PRESET, **fields) -> SACConfig:
    """The SACConfig of preset ``name`` for ``fields["robot"]`` (default Bolt) with ``fields`` changed
    on top (ValueError listing the presets)."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; valid presets: {', '.join(map(repr, PRESETS))}")
    robot = fields.get("robot", SACConfig.robot)
    return SACConfig.from_dict({**PRESETS[name], **ROBOT_PRESETS.get(name, {}).get(robot, {}), "preset": name,
                                **fields})
