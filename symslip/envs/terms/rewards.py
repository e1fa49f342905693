"""The reward r = r_S · r_P (r_S ∈ {0, 1}: survival inside the bound) and the terms that multiply r_P.

r_P = (1 − ‖τ∘q̇‖ / ‖τ_max∘q̇_max‖)(1 − ‖τ‖ / ‖τ_max‖), each factor clipped at 0, τ the mean torque
applied over the control step (the paper's). Each further term is a factor of r_P, applied in the
order of :class:`symslip.envs.config.Rewards`; the leg and swing rewards are in :mod:`.legs`."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from symslip.envs.terms.state import StepState, check_weight
from symslip.envs.terms.terminations import FALL_TILT, airborne, pitch, roll
from symslip.robots.robot import Limits

if TYPE_CHECKING:
    from symslip.envs.locomotion import LocomotionEnv

RewardTerm = Callable[[float, StepState], float]
"""A bound reward term: r_P and the step in, r_P times its factor out."""


class PowerTorque:
    """The paper's r_P of the applied torques τ and joint velocities q̇ against the card's limits."""

    def __init__(self, limits: Limits):
        self._power_norm = float(np.linalg.norm(limits.torque * limits.velocity))
        self._tau_norm = float(np.linalg.norm(limits.torque))

    def __call__(self, tau: np.ndarray, qd: np.ndarray) -> float:
        return max(0.0, 1.0 - np.linalg.norm(tau * qd) / self._power_norm) * max(0.0, 1.0 - np.linalg.norm(tau) / self._tau_norm)


@dataclass(frozen=True)
class StanceReward:
    """``stance_reward=w``: r_P × (1 − w·share of the off set's feet on the ground), the off set being
    the one not carrying the current SLIP cycle's stance (the template's ``n_stance_legs`` legs,
    alternating)."""

    weight: float
    name: ClassVar[str] = "stance_reward"
    gait: ClassVar[bool] = True

    def __post_init__(self):
        check_weight(self.name, self.weight)

    def bind(self, env: LocomotionEnv) -> RewardTerm:
        w = self.weight
        return lambda r, s: r * (1.0 - w * s.off_down / float((1.0 - s.carrying).sum()))


@dataclass(frozen=True)
class FlightReward:
    """``flight_reward=w``: the flight bound's soft form, r_P × (1 − w·share of the feet on the ground)
    at the reference's flight steps farther than FLIGHT_BOUND_MARGIN_S from its stances."""

    weight: float
    name: ClassVar[str] = "flight_reward"
    gait: ClassVar[bool] = False

    def __post_init__(self):
        check_weight(self.name, self.weight)

    def bind(self, env: LocomotionEnv) -> RewardTerm:
        w, free = self.weight, airborne(env.reference, env.config.control_hz)
        return lambda r, s: r * (1.0 - w * float(s.contacts.mean())) if free[s.step] else r


@dataclass(frozen=True)
class SyncReward:
    """``sync_reward=w``: r_P × (1 − w·share of the two stance sets that are split), a set split when
    some but not all of its feet are on the ground: the feet of a set (a quadruped's diagonal pair)
    land and lift together, as the SLIP's one leg does. A one-foot set (a biped's) is never split.
    A reflection maps the sets onto the sets, so the share is mirror-invariant."""

    weight: float
    name: ClassVar[str] = "sync_reward"
    gait: ClassVar[bool] = True

    def __post_init__(self):
        check_weight(self.name, self.weight)

    def bind(self, env: LocomotionEnv) -> RewardTerm:
        w, sets = self.weight, [np.flatnonzero(env.stance_sets.member == k) for k in (0, 1)]

        def split(contacts: np.ndarray) -> float:
            return sum(0.0 < contacts[f].sum() < len(f) for f in sets) / 2.0

        return lambda r, s: r * (1.0 - w * split(s.contacts))


@dataclass(frozen=True)
class UprightReward:
    """``upright_reward=w``: r_P × (1 − w·min(1, (roll² + pitch²) / FALL_TILT²)): the trunk's tilt in
    the fall criterion's units, 0 upright and 1 at the tilt that counts as a fall. A policy may regain
    the reference's speed after a push by tilting the trunk, which the CoM bound does not see; this
    term pays for keeping it level. A reflection flips the sign of the roll or the pitch, so the
    factor is mirror-invariant."""

    weight: float
    name: ClassVar[str] = "upright_reward"
    gait: ClassVar[bool] = False

    def __post_init__(self):
        check_weight(self.name, self.weight)

    def bind(self, env: LocomotionEnv) -> RewardTerm:
        w, scale = self.weight, 1.0 / FALL_TILT**2
        return lambda r, s: r * (1.0 - w * min(1.0, (roll(s.q) ** 2 + pitch(s.q) ** 2) * scale))
