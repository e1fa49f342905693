"""Presets: named whole configurations, resolved in four layers, each over the one before:

1. the preset's fields (:data:`PRESETS`) over SACConfig's defaults (the paper's setup);
2. the gait levers of the robot card's gait kind (:data:`GAIT_LEVERS`; the kind its
   ``alternating_stances`` declare, :attr:`symslip.robots.legs.Legs.gait_kind`), with the SLIP bound
   only: without it there is no SLIP stance to keep the legs to; for a preset that randomises its
   training envs, those of :data:`RANDOMISED_GAIT_LEVERS` over them;
3. per-robot overrides (:data:`ROBOT_OVERRIDES`, by the name in the card file and the bound), kept only
   where a measurement showed they pay;
4. the fields given.

A preset takes layers 2 and 3 as :data:`LAYERS` says. The card is read for its kind and name whether
it is named (``bolt``) or given by path (``path/to/bolt.yaml``): both resolve the same.

``paper`` is the paper's exact setup (no levers); ``default`` the best combination measured with
``experiments/time_to_run.py`` and the gait instrument (with the SLIP bound Solo trots and Bolt runs on
alternating legs); ``default-batch256`` is ``default`` without the per-robot overrides (Bolt's batch of
256, the configuration of the committed grids); ``default-no-gait-levers`` is ``default`` without the
gait levers. ``robust`` is ``default`` with a moderate domain randomisation in its training envs (payload
±20 % of the robot's mass, ground friction 0.5–1.2, motor strength ±10 %, 0–1 control steps of latency,
a push of up to 0.3 m/s at a random moment of every 3 s, the bound unchecked for 0.5 s after it), and for a
trot the flight bound's soft form; Solo's five policies all trot and take 0.3 m/s backward and lateral pushes
in 81 % and 98 % of episodes; on Bolt it costs env steps to running and makes the gait steadier under small and
lateral pushes, not yet under a 0.3 m/s backward one (docs/levers.md). Any other
configuration is reproduced from a run's ``config.json`` (``symslip train --config FILE``)."""
from __future__ import annotations

from pathlib import Path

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
        # every loss at the update's starting parameters, the actor step on the second core; a 3x larger
        # step size (Bolt seed 0: 1 000 at 170k env steps against 260k with the sequential update, lr 3e-4)
        "update": "simultaneous", "lr": 1e-3,
    },
}
PRESETS["default-batch256"] = PRESETS["default"]
PRESETS["default-no-gait-levers"] = PRESETS["default"]
PRESETS["robust"] = {**PRESETS["default"], "randomise_payload": 0.2, "randomise_friction": [0.5, 1.2],
                     "randomise_strength": 0.1, "randomise_latency": 1, "randomise_push": 0.3,
                     "randomise_push_interval_s": 3.0, "randomise_push_grace_s": 0.5}
DEFAULT_PRESET = "default"
PRESET_HELP: dict[str, str] = {
    "paper": "the paper's exact setup, no levers",
    "default": "the best measured: equivariant SAC, PD targets, the gait levers of the card's gait kind",
    "default-batch256": "default without the per-robot overrides (Bolt's batch 256: the committed grids)",
    "default-no-gait-levers": "default without the gait levers",
    "robust": "default with payload, friction, strength, latency and push randomisation (steadier under pushes)",
}
"""What each preset is, in a few words (``symslip train --help``)."""

LAYERS: dict[str, tuple[str, ...]] = {"paper": (), "default": ("gait levers", "robot"),
                                      "default-batch256": ("gait levers",), "default-no-gait-levers": ("robot",),
                                      "robust": ("gait levers", "randomised gait levers", "robot")}
"""The layers beyond its own fields that each preset takes: ``gait levers``, ``randomised gait levers``
(:data:`RANDOMISED_GAIT_LEVERS`) and ``robot`` (overrides)."""

_TROT = {"clock": "legs", "stance_bound": True}
GAIT_LEVERS: dict[str, dict] = {
    # A trot: the gait clock and the stance bound keep the card's diagonal pairs alternating in the SLIP
    # stances, and the leg reward pays the carrying pair's feet for tracking the SLIP leg (Solo: 3 of 3
    # seeds where it took 2 of 3 without it; Unitree Go1: 2 of 2 where seed 0 held at ~80 steps).
    "trot": {**_TROT, "leg_reward": 0.5},
    # A run: one leg cannot carry the paper's SLIP stance (Bolt: 1.77 m·g asked for the whole stance,
    # 1.65 available), so the robot runs on the feasible SLIP member, with rewards for the leg that
    # carries the stance (its foot landing under the CoM, as the planar SLIP's does: leg_lateral) and
    # the swinging one.
    "run": {**_TROT, "reference": "feasible", "leg_reward": 0.5, "leg_clearance": 0.03, "swing_reward": 0.5,
            "leg_lateral": True},
}
"""Fields by the card's gait kind (:attr:`symslip.robots.legs.Legs.gait_kind`), with the SLIP bound."""

RANDOMISED_GAIT_LEVERS: dict[str, dict] = {
    # Under the robust preset's randomisation a trot's diagonal pairs loosen (Solo 0.96: 2 of 5 seeds kept
    # them only loosely at 350k env steps, 1 of 5 at 450k); the flight bound's soft form, as for Unitree Go1's
    # loose seeds, gives every seed a trot (experiments/results/levers/flight_reward/).
    "trot": {"flight_reward": 0.5},
}
"""Fields by the card's gait kind for the presets that randomise the training envs, over the gait levers."""

ROBOT_OVERRIDES: dict[tuple[str, str], dict] = {
    # Bolt with SLIP: batches of 128 (1.23x the env steps/s end to end; Bolt's env steps to running about
    # the same). Solo keeps 256: with 128 its seeds 0-2 took 15-50k more env steps.
    ("bolt", "slip"): {"batch_size": 128},
    # Unitree Go1 with SLIP: the flight bound's soft form. Without it 3 of 5 seeds kept the diagonal pairs
    # only loosely (one foot of the carrying pair landing apart); with it every seed that reached a 1 000-step
    # evaluation trotted (experiments/results/time_to_run_go1_1.10/).
    ("go1", "slip"): {"flight_reward": 0.5},
}
"""Fields by (the card's name, bound), where a measurement showed they pay."""

def _card(robot: str) -> tuple[str, str | None] | None:
    """(name, gait kind) of a robot card given by name or path; None when there is no such card
    (SACConfig then names the problem)."""
    from symslip.robots import known_robots, load_robot
    from symslip.robots.legs import legs_of

    if robot not in known_robots() and not Path(robot).is_file():
        return None
    card = load_robot(robot)
    return card.name, (legs_of(card).gait_kind if card.alternating_stances is not None else None)


def resolve_preset(name: str = DEFAULT_PRESET, **fields) -> tuple[SACConfig, dict[str, str]]:
    """The SACConfig of preset ``name`` with ``fields`` on top (see the module's layers), and for each
    field the layer that set it: ``paper`` (SACConfig's default), ``preset NAME``, ``gait levers (KIND)``,
    ``robot NAME`` or ``given``. ValueError listing the presets for an unknown ``name``."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; valid presets: {', '.join(map(repr, PRESETS))}")
    layers: list[tuple[str, dict]] = [(f"preset {name}", {**PRESETS[name], "preset": name})]
    robot, bound = fields.get("robot", SACConfig.robot), fields.get("bound", SACConfig.bound)
    card = _card(str(robot)) if LAYERS[name] else None
    if card is not None:
        card_name, kind = card
        for layer, by_kind in (("gait levers", GAIT_LEVERS), ("randomised gait levers", RANDOMISED_GAIT_LEVERS)):
            if layer in LAYERS[name] and bound == "slip" and kind in by_kind:
                layers.append((f"{layer} ({kind})", by_kind[kind]))
        if "robot" in LAYERS[name]:
            layers.append((f"robot {card_name}", ROBOT_OVERRIDES.get((card_name, bound), {})))
    layers.append(("given", fields))
    values: dict = {}
    source: dict[str, str] = {}
    for label, layer in layers:
        values.update(layer)
        source.update(dict.fromkeys(layer, label))
    config = SACConfig.from_dict(values)
    return config, {key: source.get(key, "paper") for key in config.to_dict()}


def preset_config(name: str = DEFAULT_PRESET, **fields) -> SACConfig:
    """The SACConfig of preset ``name`` for ``fields["robot"]`` and ``fields["bound"]`` (default Bolt,
    SLIP) with ``fields`` changed on top (:func:`resolve_preset`)."""
    return resolve_preset(name, **fields)[0]


LEVERS: dict[str, tuple[str, tuple[str, ...]]] = {
    "clock": ("the gait clock", ("clock",)),
    "stance-bound": ("the stance bound", ("stance_bound",)),
    "leg-reward": ("the leg reward (and what rests on it: its clearance and lateral term, the swing reward)",
                   ("leg_reward", "leg_clearance", "leg_lateral", "swing_reward")),
    "leg-lateral": ("the leg reward's lateral term", ("leg_lateral",)),
    "leg-clearance": ("the leg reward's clearance (and the swing reward, whose path needs it)",
                      ("leg_clearance", "swing_reward")),
    "swing-reward": ("the swing reward", ("swing_reward",)),
    "flight-reward": ("the flight bound's soft form", ("flight_reward",)),
    "upright-reward": ("the trunk's upright reward", ("upright_reward",)),
    "feasible-reference": ("the feasible SLIP reference", ("reference",)),
    "pd": ("PD targets as actions", ("action",)),
    "joint-velocity": ("joint velocities in the observation", ("observation",)),
    "flight-start": ("flight starts", ("start",)),
    "pink-noise": ("pink exploration noise", ("exploration",)),
    "n-step": ("n-step returns", ("n_step",)),
    "layer-norm": ("the critics' LayerNorm", ("critic_norm",)),
    "curriculum": ("the ε curriculum", ("epsilon_start", "curriculum_steps")),
    "simultaneous": ("the simultaneous update", ("update",)),
    "lr": ("the larger step size", ("lr",)),
    "envs": ("8 envs at 0.25 updates per env step", ("n_envs", "utd_ratio")),
    "batch": ("the robot's batch size", ("batch_size",)),
    "randomisation": ("the domain randomisation", ("randomise_payload", "randomise_friction", "randomise_strength",
                                                  "randomise_latency", "randomise_push", "randomise_push_grace_s",
                                                  "randomise_push_grace_rules", "randomise_push_widen",
                                                  "randomise_push_rephase", "randomise_push_from")),
}
"""The levers a preset sets, by slug: what each is and the fields that carry it. An ablation sets a lever's
fields back to the paper's (SACConfig's defaults): :func:`ablations`."""


def ablations(preset: str = DEFAULT_PRESET, **fields) -> dict[str, dict]:
    """For each lever of :data:`LEVERS` that preset ``preset`` (for ``fields``' robot and bound) has on,
    the fields that switch it off: those of its fields away from the paper's, at the paper's values."""
    config, paper = preset_config(preset, **fields), SACConfig()
    out = {}
    for slug, (_, names) in LEVERS.items():
        off = {n: getattr(paper, n) for n in names if getattr(config, n) != getattr(paper, n)}
        if off:
            out[slug] = off
    return out
