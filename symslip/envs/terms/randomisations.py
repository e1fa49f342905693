"""Domain-randomisation terms: the model and the timing drawn anew at every reset from the env's own
seeded RNG (after the start's draws), each term with its options; every one is off by default.

- ``payload`` (``randomise_payload=f``): a point load of δ·m (δ ~ U[−f, f], m the robot's mass) at the
  base's CoM, which lies on the sagittal plane (the simulated inertials are group-averaged), so the
  base's CoM and inertia stay.
- ``friction`` (``randomise_friction=(lo, hi)``): the ground's friction coefficient μ ~ U[lo, hi]
  for every foot.
- ``strength`` (``randomise_strength=f``): every joint's torque limit times one s ~ U[1 − f, 1 + f]
  (torques a·τ_max and the PD law's are clipped at s·τ_max; above 1 only the PD law can use it).
- ``latency`` (``randomise_latency=k``): each action applied j ~ U{0, …, k} control steps late (the
  first j steps apply a = 0).
- ``push`` (``randomise_push=v``): in every window of ``randomise_push_interval_s`` a change of the
  base's world velocity (its magnitude ~ U[0, v] m/s, its horizontal direction ~ U[0, 2π)) at a
  uniformly drawn step of the window; the space-time bound is not checked for
  ``randomise_push_grace_s`` after each push (0: the bound as always, so a push it does not take ends
  the episode), or, with ``randomise_push_widen`` k > 1, checked in the grace at k times its widths at
  the push narrowing linearly back to its own when the grace ends (a recovery that must close the
  error in time, back onto the reference's clock); the contact rules (stance and flight bounds) are
  checked in the grace too, unless ``randomise_push_grace_rules`` (then a recovery may put a foot down
  out of the reference's turn). With ``randomise_push_rephase`` a fall ends the episode in the grace
  (base height and tilt, :func:`~symslip.envs.terms.terminations.fallen`), and when it ends the
  reference's clock is re-phased to the step of the bound nearest the CoM state within half a
  cycle (:meth:`LocomotionEnv.rephase`): a recovery is paid for surviving, and rejoins the
  reference's orbit at the phase it has reached instead of the time-locked one. The trainer's
  ``randomise_push_from`` gives training episodes their pushes only from that env step on
  (``LocomotionEnv.set_pushes``; the pushes are drawn either way, so the other draws stay).

Mirror symmetry holds: payload, friction and strength are symmetric quantities, the latency the same
for every joint, and a push's direction is mirrored with the start (``reset(options={"mirror": g})``
pushes along R_g·Δv). The physical changes (:func:`load_base`, :func:`scale_torque_limit`,
:class:`ActionDelay`, and the simulation's ``set_ground_friction``, ``add_base_velocity``) are
also those of the perturbation suite (:mod:`symslip.analysis.perturbations`). The policy's
observation keeps the nominal model."""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

if TYPE_CHECKING:
    from symslip.envs.locomotion import LocomotionEnv

MAX_LATENCY = 10
"""``randomise_latency``: the most control steps an action may be late."""
MAX_PUSH = 2.0
"""``randomise_push``: the largest base velocity change [m/s]."""
MAX_WIDEN = 20.0
"""``randomise_push_widen``: the largest factor on the bound's widths at a push."""


def load_base(sim, load: float) -> None:
    """The base's nominal mass plus ``load`` [kg] (negative: lighter), a point load at its CoM."""
    sim.set_base_mass(sim.base_mass + load)


def scale_torque_limit(env: LocomotionEnv, scale: float) -> None:
    """Every joint's torque limit ``scale`` times the card's (the env clips the applied torques at it)."""
    env.torque_limit = env.robot.limits.torque * scale


class ActionDelay:
    """The actions, each handed on ``steps`` calls late (zeros until then)."""

    def __init__(self, steps: int, shape: tuple[int, ...], dtype=np.float32):
        self.queue = [np.zeros(shape, dtype=dtype)] * int(steps)

    def __call__(self, a: np.ndarray) -> np.ndarray:
        self.queue.append(np.asarray(a))
        return self.queue.pop(0)


class Randomiser:
    """A bound randomisation: the hooks the env calls (each a no-op unless overridden)."""

    def reset(self, rng: np.random.Generator, R: np.ndarray) -> None:
        """Draw the episode's values (``R``: the start's reflection, the identity unmirrored)."""

    def action(self, a: np.ndarray) -> np.ndarray:
        """The action applied instead of ``a``."""
        return a

    def before_step(self, t: int) -> None:
        """Before the episode's ``t``-th control step (0-based)."""

    def excused(self, t: int) -> bool:
        """Whether the space-time bound goes unchecked after the ``t``-th step."""
        return False

    def excused_rules(self, t: int) -> bool:
        """Whether the contact rules go unchecked after the ``t``-th step."""
        return False

    def widening(self, t: int) -> float:
        """The factor (>= 1) on the space-time bound's widths after the ``t``-th step."""
        return 1.0

    def falls_end(self, t: int) -> bool:
        """Whether a fall ends the episode after the ``t``-th step (where the bound may not)."""
        return False

    def rephase(self, t: int) -> bool:
        """Whether the reference's clock is re-phased after the ``t``-th step, before the bound's check."""
        return False


def _fraction(name: str, value: float) -> None:
    if not (np.isfinite(value) and 0.0 < value < 1.0):
        raise ValueError(f"{name} must be a fraction in [0, 1) (0: off), got {value!r}")


@dataclass(frozen=True)
class RandomPayload:
    """``randomise_payload=f``: a point load of δ·m at the base's CoM, δ ~ U[−f, f]."""

    fraction: float
    name: ClassVar[str] = "randomise_payload"

    def __post_init__(self):
        _fraction(self.name, self.fraction)

    def bind(self, env: LocomotionEnv) -> Randomiser:
        sim, f = env.sim, self.fraction
        mass = float(sum(inertia.mass for inertia in env.model.inertias))
        if sim.base_mass - f * mass <= 0:
            raise ValueError(f"{self.name} = {f!r} would leave {env.robot.name}'s base without mass "
                             f"(base {sim.base_mass:.3g} kg of {mass:.3g} kg): give less than {sim.base_mass / mass:.3g}")

        class Bound(Randomiser):
            def reset(self, rng, R):
                self.load = float(rng.uniform(-f, f)) * mass
                load_base(sim, self.load)

        return Bound()


@dataclass(frozen=True)
class RandomFriction:
    """``randomise_friction=(lo, hi)``: the ground's friction coefficient μ ~ U[lo, hi]."""

    low: float
    high: float
    name: ClassVar[str] = "randomise_friction"

    def __post_init__(self):
        if not (np.isfinite(self.low) and np.isfinite(self.high) and 0.0 < self.low <= self.high <= 5.0):
            raise ValueError(f"{self.name} must be a range (lo, hi) with 0 < lo <= hi <= 5 (None: off), "
                             f"got {(self.low, self.high)!r}")

    def bind(self, env: LocomotionEnv) -> Randomiser:
        sim, low, high = env.sim, self.low, self.high

        class Bound(Randomiser):
            def reset(self, rng, R):
                self.friction = float(rng.uniform(low, high))
                sim.set_ground_friction(self.friction)

        return Bound()


@dataclass(frozen=True)
class RandomStrength:
    """``randomise_strength=f``: every joint's torque limit times s ~ U[1 − f, 1 + f]."""

    fraction: float
    name: ClassVar[str] = "randomise_strength"

    def __post_init__(self):
        _fraction(self.name, self.fraction)

    def bind(self, env: LocomotionEnv) -> Randomiser:
        f = self.fraction

        class Bound(Randomiser):
            def reset(self, rng, R):
                self.scale = float(rng.uniform(1.0 - f, 1.0 + f))
                scale_torque_limit(env, self.scale)

        return Bound()


@dataclass(frozen=True)
class RandomLatency:
    """``randomise_latency=k``: each action applied j ~ U{0, …, k} control steps late."""

    steps: int
    name: ClassVar[str] = "randomise_latency"

    def __post_init__(self):
        if not (isinstance(self.steps, int | np.integer) and 0 < self.steps <= MAX_LATENCY):
            raise ValueError(f"{self.name} must be an integer in [0, {MAX_LATENCY}] control steps (0: off), "
                             f"got {self.steps!r}")

    def bind(self, env: LocomotionEnv) -> Randomiser:
        k, shape = int(self.steps), env.action_space.shape

        class Bound(Randomiser):
            def reset(self, rng, R):
                self.steps = int(rng.integers(k + 1))
                self.delay = ActionDelay(self.steps, shape, np.float64)

            def action(self, a):
                return self.delay(a)

        return Bound()


@dataclass(frozen=True)
class RandomPush:
    """``randomise_push=v``: a base velocity change of magnitude ~ U[0, v] m/s in a horizontal direction
    ~ U[0, 2π) at a uniformly drawn step of every ``interval_s`` window; the bound unchecked for
    ``grace_s`` after it (or, ``widen`` k > 1, its widths × 1 + (k − 1)(1 − τ/grace_s) at τ after it),
    and the contact rules too if ``grace_rules``; ``rephase``: a fall ends the episode in the grace,
    and the reference's clock is re-phased where it ends."""

    speed: float
    interval_s: float = 3.0
    grace_s: float = 0.0
    grace_rules: bool = False
    widen: float = 0.0
    rephase: bool = False
    name: ClassVar[str] = "randomise_push"

    def __post_init__(self):
        if not (np.isfinite(self.speed) and 0.0 < self.speed <= MAX_PUSH):
            raise ValueError(f"{self.name} must be in [0, {MAX_PUSH:g}] m/s (0: off), got {self.speed!r}")
        if not (np.isfinite(self.interval_s) and self.interval_s > 0):
            raise ValueError(f"randomise_push_interval_s must be > 0 s, got {self.interval_s!r}")
        if not (np.isfinite(self.grace_s) and 0.0 <= self.grace_s <= self.interval_s):
            raise ValueError(f"randomise_push_grace_s must be in [0, randomise_push_interval_s = "
                             f"{self.interval_s:g}] s, got {self.grace_s!r}")
        if self.grace_rules and not self.grace_s:
            raise ValueError("randomise_push_grace_rules excuses the contact rules in the push's grace: "
                             "it needs randomise_push_grace_s > 0")
        if not (np.isfinite(self.widen) and (self.widen == 0 or 1.0 < self.widen <= MAX_WIDEN)):
            raise ValueError(f"randomise_push_widen must be in (1, {MAX_WIDEN:g}] (0: the grace leaves the bound "
                             f"unchecked), got {self.widen!r}")
        if self.widen and not self.grace_s:
            raise ValueError("randomise_push_widen widens the bound over the push's grace: it needs "
                             "randomise_push_grace_s > 0")
        if self.rephase and not self.grace_s:
            raise ValueError("randomise_push_rephase re-phases the reference's clock where the push's grace ends: "
                             "it needs randomise_push_grace_s > 0")

    def bind(self, env: LocomotionEnv) -> Randomiser:
        sim, v, episode, rules = env.sim, self.speed, env.config.max_episode_steps, self.grace_rules
        every = max(1, int(round(self.interval_s / env.dt)))
        grace, widen, rephase = int(round(self.grace_s / env.dt)), self.widen, self.rephase

        class Bound(Randomiser):
            active = True  # False: the episodes drawn from now on have no push (LocomotionEnv.set_pushes)

            def reset(self, rng, R):
                starts = np.arange(0, episode, every)
                steps = starts + rng.integers(every, size=len(starts))
                size = rng.uniform(0.0, v, len(starts))
                angle = rng.uniform(0.0, 2.0 * np.pi, len(starts))
                dv = np.stack([size * np.cos(angle), size * np.sin(angle), np.zeros(len(starts))], axis=1) @ R.T
                self.pushes = {int(t): d for t, d in zip(steps, dv) if t < episode} if self.active else {}
                self.last = -grace - 1

            def before_step(self, t):
                dv = self.pushes.get(t)
                if dv is not None:
                    sim.add_base_velocity(dv)
                    self.last = t

            def excused(self, t):
                return not widen and t - self.last < grace

            def widening(self, t):
                since = t - self.last
                return 1.0 + (widen - 1.0) * (1.0 - since / grace) if widen and 0 <= since < grace else 1.0

            def excused_rules(self, t):
                return rules and t - self.last < grace

            def falls_end(self, t):
                return rephase and t - self.last < grace

            def rephase(self, t):
                return rephase and t - self.last == grace

        return Bound()
