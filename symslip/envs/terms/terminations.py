"""Termination terms: the space-time bound around the SLIP reference and the gait's contact rules.

An episode ends where the CoM state leaves the bound (:func:`symslip.slip.make_bound`: ``slip``, the
paper's B, or ``const``, B_const; the violated dimensions named in ``info["violated"]``), or where a
contact rule fails (its name added to them), or where the base pitches too far (``pitch_bound``).
These rules are deviations from the paper; each can be switched off and on while the env lives (the
trainer's curriculum), so the config says which rules the task has, ``env.curriculum`` which of them
are on now (all when the env is built). A push's grace may excuse the contact rules
(``randomise_push_grace_rules``), never the pitch bound; in a re-phasing grace
(``randomise_push_rephase``) a fall (:func:`fallen`) ends the episode in the bound's place."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from symslip.envs.terms.state import StepState
from symslip.slip import SlipReference

if TYPE_CHECKING:
    from symslip.envs.locomotion import LocomotionEnv

FLIGHT_BOUND_MARGIN_S = 0.025
"""``flight_bound``: feet may touch down this early before, and lift off this late after, the reference's stance [s]."""

Rule = Callable[[StepState], bool]
"""A bound contact rule: whether it fails at the step."""


def airborne(reference: SlipReference, control_hz: float) -> np.ndarray:
    """Per reference step: a flight step farther than FLIGHT_BOUND_MARGIN_S from the stances."""
    margin = int(round(FLIGHT_BOUND_MARGIN_S * control_hz))  # flight steps this close to a stance are free
    near = np.convolve(reference.in_stance.astype(float), np.ones(2 * margin + 1), mode="same") > 0
    return ~near


@dataclass(frozen=True)
class SpaceTimeBound:
    """The bound of the CoM state: ``kind`` "slip" (paper) or "const", half-widths ``epsilon`` ×
    the reference's (None: the kind's default, 0.75 or 2.0)."""

    kind: str = "slip"
    epsilon: float | None = None

    def __post_init__(self):
        if self.epsilon is not None and not (np.isfinite(self.epsilon) and self.epsilon > 0):
            raise ValueError(f"bound epsilon must be a positive finite number, got {self.epsilon!r}")


@dataclass(frozen=True)
class StanceBound:
    """``stance_bound``: the episode ends (violated dimension ``stance_legs``) at a step of the
    reference's stance where a foot of the off set (not carrying the cycle's stance) is on the
    ground; ``stance_reward`` is its soft form."""

    name: ClassVar[str] = "stance_bound"
    violated: ClassVar[str] = "stance_legs"
    gait: ClassVar[bool] = True
    contact: ClassVar[bool] = True

    def bind(self, env: LocomotionEnv) -> Rule:
        in_stance = env.reference.in_stance
        return lambda s: in_stance[s.step] and s.off_down > 0


@dataclass(frozen=True)
class FlightBound:
    """``flight_bound``: the episode ends (violated dimension ``flight_contact``) where any foot is on
    the ground in the reference's flight farther than FLIGHT_BOUND_MARGIN_S from its stances: the
    template's flight, no tap or shuffle step in it; ``flight_reward`` is its soft form."""

    name: ClassVar[str] = "flight_bound"
    violated: ClassVar[str] = "flight_contact"
    gait: ClassVar[bool] = False
    contact: ClassVar[bool] = True

    def bind(self, env: LocomotionEnv) -> Rule:
        free = airborne(env.reference, env.config.control_hz)
        return lambda s: free[s.step] and s.contacts.any()


def roll(q: np.ndarray) -> float:
    """The base's roll [rad] (Z-Y-X Euler angles) of a configuration ``q`` with the base
    quaternion (x, y, z, w) at ``q[3:7]``."""
    x, y, z, w = q[3:7]
    return float(np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y)))


def pitch(q: np.ndarray) -> float:
    """The base's pitch [rad] (Z-Y-X Euler angles) of a configuration ``q`` with the base
    quaternion (x, y, z, w) at ``q[3:7]``."""
    x, y, z, w = q[3:7]
    return float(np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0)))


FALL_HEIGHT = 0.5
"""A fall: the base frame below this fraction of the leg's rest length r0 above the ground…"""
FALL_TILT = 0.8
"""…or roll or pitch beyond this [rad]."""
FALL_CAUSES = ("height", "pitch", "roll")
"""How a robot falls (:func:`fall_cause`)."""


def fall_cause(height: float, roll_angle: float, pitch_angle: float, r0: float) -> str | None:
    """How a base at ``height`` above the ground, rolled and pitched by the given angles [rad], has
    fallen: ``"height"`` (below FALL_HEIGHT·r0), else ``"pitch"`` or ``"roll"`` (the larger, beyond
    FALL_TILT); None: it stands."""
    if height < FALL_HEIGHT * r0:
        return "height"
    if max(abs(roll_angle), abs(pitch_angle)) > FALL_TILT:
        return "pitch" if abs(pitch_angle) >= abs(roll_angle) else "roll"
    return None


def fallen(q: np.ndarray, r0: float) -> bool:
    """Whether the base of configuration ``q`` has fallen (:func:`fall_cause`) over the flat ground."""
    return fall_cause(q[2], roll(q), pitch(q), r0) is not None


@dataclass(frozen=True)
class PitchBound:
    """``pitch_bound``: the episode ends (violated dimension ``pitch``) where the base pitches
    beyond ±``limit`` rad. It is invariant under the robot's reflections (a sagittal mirror keeps
    the pitch, a transverse one flips its sign). After a backward push, a policy may regain the
    reference's forward speed within a few control steps by pitching the trunk back, which the CoM
    bound does not see; this rule bounds that pitch (on Bolt it did not buy the backward push:
    docs/robustness.md)."""

    limit: float

    name: ClassVar[str] = "pitch_bound"
    violated: ClassVar[str] = "pitch"
    gait: ClassVar[bool] = False
    contact: ClassVar[bool] = False

    def __post_init__(self):
        if isinstance(self.limit, bool) or not (np.isfinite(self.limit) and 0 < self.limit < np.pi / 2):
            raise ValueError(f"pitch_bound must be in (0, pi/2) rad (0: off), got {self.limit!r}")

    def bind(self, env: LocomotionEnv) -> Rule:
        limit = self.limit
        return lambda s: abs(pitch(s.q)) > limit
