"""The locomotion env's configuration: one frozen, validated, nested object whose defaults are the
paper's. A term that is off is None; a lever's options live in its term."""
from __future__ import annotations

import inspect
from dataclasses import dataclass

import numpy as np

from symslip.envs.terms.legs import LEG_REWARD_SCALE, LegReward, SwingReward
from symslip.envs.terms.observations import CLOCKS, OBSERVATIONS
from symslip.envs.terms.randomisations import (RandomFriction, RandomLatency, RandomPayload, RandomPush,
                                               RandomStrength)
from symslip.envs.terms.rewards import FlightReward, StanceReward, SyncReward, UprightReward
from symslip.envs.terms.starts import GAIT_STARTS, STARTS
from symslip.envs.terms.terminations import FlightBound, PitchBound, SpaceTimeBound, StanceBound

ACTIONS = ("torque", "pd")
"""Valid values of ``action``: the torque limits scaled by a ∈ [−1, 1]^n (paper), or joint targets
q* = posture + s·a tracked by the card's PD gains at the physics rate (torques still clipped)."""
REFERENCES = ("paper", "feasible")
"""Valid values of ``reference``: the paper's SLIP orbit (k_rel = 10.7, apex 1.05 r0), or the member
of the orbit family at the same speed whose stance force per leg is closest to what the legs'
actuators can give (:func:`symslip.slip.feasible_reference_params`; its stiffer leg also narrows
the bound, whose widths scale with the reference's velocity swings)."""


def _choice(name: str, value: str, valid: tuple[str, ...]) -> None:
    if value not in valid:
        raise ValueError(f"unknown {name} {value!r}; valid: {', '.join(map(repr, valid))}")


@dataclass(frozen=True)
class Reference:
    """The SLIP reference: ``kind`` (:data:`REFERENCES`), the paper's relative leg stiffness k_rel and
    apex CoM height [r0] (None: 1.05, or the feasible orbit's, which also replaces k_rel)."""

    kind: str = "paper"
    k_rel: float = 10.7
    apex_height: float | None = None

    def __post_init__(self):
        _choice("reference", self.kind, REFERENCES)
        if self.apex_height is not None and self.kind == "feasible":
            raise ValueError("apex_height is chosen by reference 'feasible'; give one or the other")
        if self.apex_height is not None and not (np.isfinite(self.apex_height) and self.apex_height > 0):
            raise ValueError(f"apex_height must be a positive number (units of r0), got {self.apex_height!r}")


@dataclass(frozen=True)
class Observation:
    """The observation's terms: ``fields`` (:data:`OBSERVATIONS`) and the gait ``clock`` (:data:`CLOCKS`)."""

    fields: str = "paper"
    clock: str = "none"

    def __post_init__(self):
        _choice("observation", self.fields, OBSERVATIONS)
        _choice("clock", self.clock, CLOCKS)


@dataclass(frozen=True)
class Rewards:
    """The terms that multiply r_P, applied in this order (None: off, the paper's)."""

    stance: StanceReward | None = None
    leg: LegReward | None = None
    swing: SwingReward | None = None
    flight: FlightReward | None = None
    sync: SyncReward | None = None
    upright: UprightReward | None = None

    def __post_init__(self):
        if self.swing is not None and (self.leg is None or self.leg.clearance <= 0):
            raise ValueError("swing_reward's path runs leg_clearance above the ground: it needs leg_clearance > 0 "
                             "(on the ground it would reward the off set for touching down in the stance)")

    def terms(self) -> list:
        return [t for t in (self.stance, self.leg, self.swing, self.flight, self.sync, self.upright) if t is not None]


@dataclass(frozen=True)
class Terminations:
    """The space-time ``bound``, the contact rules and the pitch bound, checked in this order (None:
    off, the paper's)."""

    bound: SpaceTimeBound = SpaceTimeBound()
    stance: StanceBound | None = None
    flight: FlightBound | None = None
    pitch: PitchBound | None = None

    def rules(self) -> list:
        return [t for t in (self.stance, self.flight, self.pitch) if t is not None]


@dataclass(frozen=True)
class Randomisation:
    """The model and timing drawn at every reset (:mod:`~symslip.envs.terms.randomisations`; None: off,
    the nominal model), drawn in this order."""

    payload: RandomPayload | None = None
    friction: RandomFriction | None = None
    strength: RandomStrength | None = None
    latency: RandomLatency | None = None
    push: RandomPush | None = None

    def terms(self) -> list:
        return [t for t in (self.payload, self.friction, self.strength, self.latency, self.push) if t is not None]


@dataclass(frozen=True)
class EnvConfig:
    """A locomotion task at signed target ``speed`` [m/s]; defaults are the paper's."""

    speed: float = 1.05
    control_hz: float = 200.0
    substeps: int = 5
    max_episode_steps: int = 1000
    reset_noise: float = 0.02  # uniform joint-position noise [rad] and velocity noise [rad/s] / 10
    action: str = "torque"
    start: str = "apex"
    reference: Reference = Reference()
    observation: Observation = Observation()
    rewards: Rewards = Rewards()
    terminations: Terminations = Terminations()
    randomisation: Randomisation = Randomisation()

    def __post_init__(self):
        if self.max_episode_steps < 1 or self.substeps < 1 or self.control_hz <= 0:
            raise ValueError("max_episode_steps and substeps must be >= 1 and control_hz > 0")
        _choice("action", self.action, ACTIONS)
        _choice("start", self.start, STARTS)

    @property
    def gait(self) -> bool:
        """Whether a term needs the card's alternating stances (the gait clock's foot sets)."""
        terms = [*self.rewards.terms(), *self.terminations.rules()]
        return self.observation.clock != "none" or self.start in GAIT_STARTS or any(t.gait for t in terms)

    @classmethod
    def from_flat(cls, speed: float = 1.05, bound: str = "slip", epsilon: float | None = None,
                  control_hz: float = 200.0, substeps: int = 5, max_episode_steps: int = 1000,
                  reset_noise: float = 0.02, k_rel: float = 10.7, action: str = "torque",
                  observation: str = "paper", start: str = "apex", reference: str = "paper",
                  apex_height: float | None = None, clock: str = "none", stance_reward: float = 0.0,
                  stance_bound: bool = False, leg_reward: float = 0.0, flight_bound: bool = False,
                  flight_reward: float = 0.0, leg_clearance: float = 0.0, leg_scale: float = LEG_REWARD_SCALE,
                  swing_reward: float = 0.0, leg_lateral: bool = False, randomise_payload: float = 0.0,
                  randomise_friction: tuple[float, float] | None = None, randomise_strength: float = 0.0,
                  randomise_latency: int = 0, randomise_push: float = 0.0, randomise_push_interval_s: float = 3.0,
                  randomise_push_grace_s: float = 0.0, sync_reward: float = 0.0,
                  randomise_push_grace_rules: bool = False, randomise_push_widen: float = 0.0,
                  pitch_bound: float = 0.0, randomise_push_rephase: bool = False,
                  upright_reward: float = 0.0) -> EnvConfig:
        """The config of the flat env fields that :class:`symslip.sac.SACConfig` (and ``make_env``)
        use: a weight 0 or False (``pitch_bound``: 0) turns a term off; ``leg_clearance``,
        ``leg_scale`` and ``leg_lateral`` are the leg reward's options; a randomisation 0 or None is
        off, ``randomise_push_interval_s``, ``randomise_push_grace_s``, ``randomise_push_grace_rules``,
        ``randomise_push_widen`` and ``randomise_push_rephase`` are the push's options."""
        if leg_reward == 0 and leg_lateral:
            raise ValueError("leg_lateral adds a term to leg_reward's kernel: it needs leg_reward > 0")
        if leg_reward == 0 and leg_clearance > 0:
            raise ValueError("leg_clearance shapes leg_reward's flight target: it needs leg_reward > 0")
        off = lambda w, term: None if w == 0 else term(w)  # noqa: E731
        leg = None if leg_reward == 0 else LegReward(float(leg_reward), float(leg_clearance), float(leg_scale),
                                                     bool(leg_lateral))
        return cls(speed=float(speed), control_hz=float(control_hz), substeps=int(substeps),
                   max_episode_steps=int(max_episode_steps), reset_noise=float(reset_noise), action=action,
                   start=start,
                   reference=Reference(reference, float(k_rel), None if apex_height is None else float(apex_height)),
                   observation=Observation(observation, clock),
                   rewards=Rewards(off(float(stance_reward), StanceReward), leg, off(float(swing_reward), SwingReward),
                                   off(float(flight_reward), FlightReward), off(float(sync_reward), SyncReward),
                                   off(float(upright_reward), UprightReward)),
                   terminations=Terminations(SpaceTimeBound(bound, epsilon), StanceBound() if stance_bound else None,
                                             FlightBound() if flight_bound else None,
                                             off(float(pitch_bound), PitchBound)),
                   randomisation=_randomisation(randomise_payload, randomise_friction, randomise_strength,
                                                randomise_latency, randomise_push, randomise_push_interval_s,
                                                randomise_push_grace_s, randomise_push_grace_rules,
                                                randomise_push_widen, randomise_push_rephase))

    @classmethod
    def flat_fields(cls) -> tuple[str, ...]:
        """The names :meth:`from_flat` takes."""
        return tuple(p for p in inspect.signature(cls.from_flat).parameters)


def _number(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{name} must be a number, got {value!r}")
    return float(value)


def _randomisation(payload, friction, strength, latency, push, interval_s, grace_s, grace_rules,
                   widen, rephase) -> Randomisation:
    """The randomisation section of the flat fields (a value 0 or None: off; a negative one is named)."""
    values = {"randomise_payload": payload, "randomise_strength": strength, "randomise_push": push}
    for name, value in values.items():
        if _number(name, value) < 0:
            raise ValueError(f"{name} must be >= 0 (0: off), got {value!r}")
    if isinstance(latency, bool) or not isinstance(latency, int | np.integer) or latency < 0:
        raise ValueError(f"randomise_latency must be an integer >= 0 control steps (0: off), got {latency!r}")
    if friction is not None and (isinstance(friction, str) or np.ndim(friction) != 1 or len(friction) != 2):
        raise ValueError(f"randomise_friction must be a range [lo, hi] (None: off), got {friction!r}")
    if not isinstance(rephase, bool | np.bool_):
        raise ValueError(f"randomise_push_rephase must be true or false, got {rephase!r}")
    if not push and (interval_s != RandomPush.interval_s or grace_s != RandomPush.grace_s or grace_rules or widen
                     or rephase):
        raise ValueError("randomise_push_interval_s, randomise_push_grace_s, randomise_push_grace_rules, "
                         "randomise_push_widen and randomise_push_rephase are the push's options: they need "
                         "randomise_push > 0")
    return Randomisation(
        payload=RandomPayload(float(payload)) if payload else None,
        friction=None if friction is None else RandomFriction(*(_number("randomise_friction", v) for v in friction)),
        strength=RandomStrength(float(strength)) if strength else None,
        latency=RandomLatency(int(latency)) if latency else None,
        push=RandomPush(float(push), _number("randomise_push_interval_s", interval_s),
                        _number("randomise_push_grace_s", grace_s), bool(grace_rules),
                        _number("randomise_push_widen", widen), bool(rephase)) if push else None)
