"""SAC configuration: every number a user might change, with the paper's values as defaults."""
from __future__ import annotations

import dataclasses
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

SYMMETRY_MODES = ("loss", "augment", "equivariant")
"""Composable symmetry mechanisms; a mode string is "none" or a '+'-join of these."""


def parse_symmetry(mode: str) -> frozenset[str]:
    """ "loss+augment" -> {"loss", "augment"}; "none" -> {} (ValueError naming the valid modes)."""
    parts = [p.strip() for p in mode.split("+")] if mode.strip() != "none" else []
    bad = [p for p in parts if p not in SYMMETRY_MODES]
    if bad or not (parts or mode.strip() == "none"):
        raise ValueError(f"unknown symmetry mode {mode!r}: valid modes are 'none', "
                         f"{', '.join(repr(m) for m in SYMMETRY_MODES)} or a '+'-combination "
                         f"such as 'loss+augment'")
    return frozenset(parts)


@dataclass
class SACConfig:
    """Symmetric SAC on a symslip locomotion env (or any env exposing a ``symmetry``)."""

    # task
    robot: str = "bolt"
    speed: float = 1.05
    bound: str = "slip"
    epsilon: float | None = None          # None: the env's default for the bound
    max_episode_steps: int = 1000
    action: str = "torque"                # "torque" (paper) | "pd": joint PD targets around the card's posture
    observation: str = "paper"            # "paper" | "joint_velocity": the paper's + q̇/q̇_max | "lateral": also y_G − y_S
    start: str = "apex"                   # "apex" (paper) | "flight": a random flight step of the first cycle
                                          # | "wide": ... from a wide random posture (feet clear)
                                          # | "stance": mid-stride, one stance set on the ground
                                          # | "stride": flight, towards the card's stride_posture
    reference: str = "paper"              # "paper" | "feasible": the SLIP orbit the legs can best push
    apex_height: float | None = None      # the SLIP reference's apex CoM height [r0] (None: 1.05, or the feasible one's)
    clock: str = "none"                   # "none" (paper) | "legs": per-foot stride phases of the alternating stances
    stance_reward: float = 0.0            # w: r_P × (1 − w·share of the off stance set's feet on the ground); 0: paper
    stance_bound: bool = False            # True: an off-set foot on the ground in the reference's stance ends the episode
    stance_bound_from: int = 0            # its curriculum: training episodes have it from this env step on (0: from the start)
    leg_reward: float = 0.0               # w: r_P × (1 − w + w·kernel of the carrying set's feet on the SLIP leg); 0: paper
    flight_bound: bool = False            # True: a foot on the ground in the reference's flight (25 ms from its stances) ends the episode
    flight_bound_from: int = 0            # its curriculum: training episodes have it from this env step on (0: from the start)
    flight_reward: float = 0.0            # w: its soft form, r_P × (1 − w·share of the feet down there); 0: paper
    pitch_bound: float = 0.0              # θ [rad]: the base pitching beyond ±θ ends the episode, never excused by a push's grace (0: off)
    leg_clearance: float = 0.0            # h [m]: leg_reward's flight target raised by h·cos(φ/2) (0: the SLIP foot's own height)
    swing_reward: float = 0.0             # w: r_P × (1 − w + w·kernel of the off set's feet on a swing path, behind → ahead of the hip, in stance); 0: paper
    leg_scale: float = 0.25               # σ / r0 of leg_reward's kernel exp(−‖e‖²/σ²) (wider: a signal for a far, tucked foot)
    sync_reward: float = 0.0              # w: r_P × (1 − w·share of the stance sets with some but not all feet down); 0: paper
    upright_reward: float = 0.0           # w: r_P × (1 − w·min(1, (roll² + pitch²) / 0.8²)), the trunk's tilt; 0: paper
    leg_lateral: bool = False             # True: leg_reward's kernel also pays for the carrying set's mean foot y at the CoM's (the SLIP's planar foot point)
    epsilon_start: float | None = None    # bound curriculum: ε from this value down to the task's ε ...
    curriculum_steps: int = 0             # ... linearly over these env steps (0: no curriculum)
    # domain randomisation, drawn at every reset of a training env (evaluations: the nominal model); 0 / None: off
    randomise_payload: float = 0.0        # f: a point load of δ·(robot's mass) at the base's CoM, δ ~ U[−f, f]
    randomise_friction: tuple[float, float] | None = None  # (lo, hi): the ground's friction coefficient ~ U[lo, hi]
    randomise_strength: float = 0.0       # f: every joint's torque limit × s, s ~ U[1 − f, 1 + f]
    randomise_latency: int = 0            # k: each action applied U{0..k} control steps late
    randomise_push: float = 0.0           # v [m/s]: a base velocity change ~ U[0, v], horizontal direction ~ U[0, 2π) ...
    randomise_push_interval_s: float = 3.0  # ... at a random step of every window this long
    randomise_push_grace_s: float = 0.0   # the space-time bound unchecked this long after each push (0: checked)
    randomise_push_grace_rules: bool = False  # True: the contact rules (stance, flight bound) unchecked in that grace too
    randomise_push_widen: float = 0.0     # k > 1: in that grace the bound checked at k× its widths, narrowing linearly to 1× (0: unchecked)
    randomise_push_rephase: bool = False  # True: a fall ends the episode in that grace, and the reference's clock is re-phased where it ends
    randomise_push_from: int = 0          # the pushes' curriculum: training episodes have them from this env step on (0: from the start)
    # symmetry
    symmetry: str = "none"                # "none" | "loss" | "augment" | "equivariant" | '+'-combination
    sym_loss_weight: float = 1.0
    # SAC
    total_steps: int = 1_000_000
    gamma: float = 0.995
    lr: float = 3e-4
    batch_size: int = 256
    hidden: tuple[int, ...] = (256, 256)
    critic_norm: str = "none"             # "none" (paper) | "layer": LayerNorm on the critics' hidden layers
                                          # | "batch_renorm": CrossQ's batch renormalisation (update="crossq" only)
    tau: float = 0.005
    init_alpha: float = 0.05             # rewards are in [0, 1]: alpha = 1 lets entropy swamp them early
    target_entropy: float | None = None   # None: −|A|
    buffer_size: int = 1_000_000
    warmup_steps: int = 5_000             # uniform random actions, no updates
    utd_ratio: float = 1.0                # gradient updates per env step (may be fractional)
    n_envs: int = 1                       # envs stepped together by the collector (one batched forward)
    env_workers: int = 0                  # processes holding the envs (0: the learner's), stepping them while
                                          # the learner updates (one collector step of policy lag)
    n_step: int = 1                       # n-step returns (1: SAC's one-step target)
    exploration: str = "white"            # "white" (SAC's Gaussian) | "pink": colored noise 1/f^noise_beta
    noise_beta: float = 1.0
    update: str = "sequential"            # "sequential" (the actor step sees the critics after theirs) | "simultaneous": every
                                          # loss at the update's starting parameters, the actor step on a 2nd thread where threads ≥ 2
                                          # | "crossq": CrossQ's (no target critics, one critic call on (s, a) and (s', a'))
    policy_delay: int = 1                 # update="crossq": an actor step every this many updates (CrossQ: 3)
    adam_beta1: float = 0.9               # every Adam's β1 (CrossQ: 0.5)
    device: str = "cpu"                   # learner device: "cpu" | "cuda" | "auto"; collection stays on CPU
    threads: int = 1                      # torch intra-op threads of the training process (0: one per core it may use,
                                          # less env_workers unless affinity="split"); results do not depend on it (tested), only speed
    affinity: str = "none"                # "none" | "split": main learner thread on half the cores, the actor-step thread
                                          # and env workers on the other half (symslip.sac.cores); only speed changes
    # bookkeeping
    seed: int = 0
    log_interval: int = 1_000             # env steps between loss rows in metrics.csv / TensorBoard
    checkpoint_interval: int = 20_000     # env steps between checkpoints (running episodes are cut there)
    eval_interval: int = 0                # env steps between deterministic evaluations (eval.csv); 0: none
    eval_episodes: int = 3
    time_limit_s: float = 0.0             # stop (with policy.pt) after this much training wall-clock; 0: none
    stop_eval_length: int = 0             # stop once the mean evaluation length reaches this; 0: never
    preset: str = "paper"                 # the preset the run started from (record only)
    env_kwargs: dict = field(default_factory=dict)  # further keyword arguments of the env factory

    def __post_init__(self) -> None:
        self.hidden = tuple(int(h) for h in self.hidden)
        if isinstance(self.randomise_friction, list):
            self.randomise_friction = tuple(self.randomise_friction)
        self.validate()

    @property
    def modes(self) -> frozenset[str]:
        return parse_symmetry(self.symmetry)

    def validate(self) -> None:
        """ValueError naming the first bad field."""
        from symslip.robots import known_robots

        if self.robot not in known_robots() and not Path(self.robot).is_file():
            raise ValueError(f"unknown robot {self.robot!r}: known robots are {', '.join(known_robots())} "
                             f"(or give the path of a robot card)")
        self.modes  # noqa: B018  (raises on a bad mode string)
        from symslip.sac.collector import EXPLORATION

        # action / observation / start / reference / clock are the env's levers: the env checks them when it is built.
        from symslip.sac.symmetry import CRITIC_NORMS

        from symslip.sac.update import UPDATES

        from symslip.sac.cores import AFFINITIES

        choices = {"exploration": EXPLORATION, "device": ("cpu", "cuda", "auto"), "critic_norm": CRITIC_NORMS,
                   "update": tuple(UPDATES), "affinity": AFFINITIES}
        for name, valid in choices.items():
            if getattr(self, name) not in valid:
                raise ValueError(f"invalid SACConfig.{name} = {getattr(self, name)!r}; valid: "
                                 f"{', '.join(map(repr, valid))}")
        checks = {"gamma": 0 < self.gamma <= 1, "lr": self.lr > 0, "batch_size": self.batch_size > 0,
                  "tau": 0 < self.tau <= 1, "init_alpha": self.init_alpha > 0,
                  "buffer_size": self.buffer_size >= self.batch_size, "warmup_steps": self.warmup_steps >= 0,
                  "utd_ratio": self.utd_ratio > 0, "total_steps": self.total_steps >= 0,
                  "sym_loss_weight": self.sym_loss_weight >= 0, "max_episode_steps": self.max_episode_steps > 0,
                  "log_interval": self.log_interval > 0, "checkpoint_interval": self.checkpoint_interval > 0,
                  "hidden": len(self.hidden) > 0 and min(self.hidden) > 0, "n_envs": self.n_envs >= 1, "n_step": self.n_step >= 1,
                  "curriculum_steps": self.curriculum_steps >= 0, "eval_interval": self.eval_interval >= 0,
                  "eval_episodes": self.eval_episodes >= 1, "time_limit_s": self.time_limit_s >= 0,
                  "stop_eval_length": self.stop_eval_length >= 0,
                  "epsilon_start": self.epsilon_start is None or self.epsilon_start > 0,
                  "apex_height": self.apex_height is None or self.apex_height > 0,
                  "leg_scale": self.leg_scale > 0, "threads": isinstance(self.threads, int) and self.threads >= 0,
                  "stance_reward": 0 <= self.stance_reward <= 1, "leg_reward": 0 <= self.leg_reward <= 1,
                  "flight_reward": 0 <= self.flight_reward <= 1, "swing_reward": 0 <= self.swing_reward <= 1,
                  "sync_reward": 0 <= self.sync_reward <= 1, "upright_reward": 0 <= self.upright_reward <= 1,
                  "pitch_bound": 0 <= self.pitch_bound < math.pi / 2,
                  "stance_bound_from": self.stance_bound_from >= 0 and (self.stance_bound or not self.stance_bound_from),
                  "flight_bound_from": self.flight_bound_from >= 0 and (self.flight_bound or not self.flight_bound_from),
                  "randomise_push_from": self.randomise_push_from >= 0 and (self.randomise_push > 0
                                                                            or not self.randomise_push_from),
                  "policy_delay": isinstance(self.policy_delay, int) and self.policy_delay >= 1,
                  "adam_beta1": 0 <= self.adam_beta1 < 1}
        for name, ok in checks.items():
            if not ok:
                raise ValueError(f"invalid SACConfig.{name} = {getattr(self, name)!r}")
        if self.update != "crossq" and (self.critic_norm == "batch_renorm" or self.policy_delay != 1):
            bad = "critic_norm = 'batch_renorm'" if self.critic_norm == "batch_renorm" else \
                f"policy_delay = {self.policy_delay}"
            raise ValueError(f"SACConfig.{bad} needs update = 'crossq' (got {self.update!r}): batch-renormalised "
                             f"critics and a policy delay are CrossQ's, whose update has no target critics")
        if self.affinity == "split" and not hasattr(os, "sched_setaffinity"):
            raise ValueError("SACConfig.affinity = 'split' pins threads with os.sched_setaffinity, which this "
                             "platform lacks (Linux only); use affinity = 'none'")
        if not (isinstance(self.env_workers, int) and 0 <= self.env_workers <= self.n_envs):
            raise ValueError(f"invalid SACConfig.env_workers = {self.env_workers!r}; valid: an integer from 0 "
                             f"(envs in the learner's process) to SACConfig.n_envs = {self.n_envs}")

    def nominal(self) -> "SACConfig":
        """This config with every domain randomisation off: the task that evaluations run."""
        return dataclasses.replace(self, **{f.name: f.default for f in dataclasses.fields(self)
                                            if f.name.startswith("randomise_")})

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["hidden"] = list(self.hidden)
        if d["randomise_friction"] is not None:
            d["randomise_friction"] = list(d["randomise_friction"])
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "SACConfig":
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"unknown SACConfig fields {unknown}; valid fields: {sorted(names)}")
        return cls(**d)

    def save(self, path: Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")

    @classmethod
    def load(cls, path: Path) -> "SACConfig":
        return cls.from_dict(json.loads(Path(path).read_text()))
