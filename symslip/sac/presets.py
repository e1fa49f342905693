"""Presets: named whole configurations. ``paper`` is the paper's exact setup (SACConfig's defaults);
``default`` is the best combination measured with ``experiments/time_to_run.py`` (README table)."""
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
DEFAULT_PRESET = "default"


def preset_config(name: str = DEFAULT_PRESET, **fields) -> SACConfig:
    """The SACConfig of preset ``name`` with ``fields`` changed on top (ValueError listing the presets)."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; valid presets: {', '.join(map(repr, PRESETS))}")
    return SACConfig.from_dict({**PRESETS[name], "preset": name, **fields})
