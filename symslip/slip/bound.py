"""Space-time bounds around the SLIP reference (episode termination).

A bound is a centre c(k) and a half-width ρ(k) per control step k over the CoM state
s = [x, y, z, ẋ, ẏ, ż]; the robot is inside iff |s_G − c(k)| < ρ(k) in every dimension
(strict; NaN is outside).

- SlipBound (B, the paper's): c = s_S(k), ρ = ε·[∞, r0/2, r0/4, Δẋ_S, Δż_S/2, Δż_S/2], with
  Δ = max − min of that SLIP velocity over the current gait cycle; ε = 0.75.
- ConstBound (B_const, "without SLIP"): bounds only the lateral position and the forward
  velocity, c = [·, 0, ·, ẋ_des, ·, ·], ρ = ε·[∞, r0/2, ∞, Δẋ_S, ∞, ∞]; ε = 2.0. The forward
  velocity half-width uses the SLIP gait's Δẋ_S as the natural scale of the in-stride speed
  oscillation at that speed, so both bounds share one robot- and speed-dependent unit.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np

from .reference import SlipReference

__all__ = ["DIMS", "BoundCheck", "ConstBound", "SlipBound", "make_bound"]

DIMS = ("x", "y", "z", "xdot", "ydot", "zdot")


@dataclass(frozen=True)
class BoundCheck:
    """Result of one check: ``inside`` and the names (from DIMS) of violated dimensions."""

    inside: bool
    violated: tuple[str, ...]


_INSIDE = BoundCheck(True, ())


class _Bound:
    kind: str
    default_epsilon: float

    def __init__(self, reference: SlipReference, epsilon: float, centre: np.ndarray, unit_rho: np.ndarray):
        self.reference = reference
        self._centre, self._unit_rho = centre, unit_rho  # ρ(k) = ε · unit_rho(k)
        self._centre.flags.writeable = self._unit_rho.flags.writeable = False
        self._scale(epsilon)

    def _scale(self, epsilon: float) -> None:
        self.epsilon = epsilon  # ρ is formed where it is read: a curriculum changes ε at every collector step

    def with_epsilon(self, epsilon: float | None) -> _Bound:
        """The same bound at another ε (None: the kind's default), sharing this one's centre and
        unit half-widths; equal bit for bit to one built anew (a curriculum rescales it every step)."""
        bound = copy.copy(self)
        bound._scale(self._epsilon(epsilon, self.default_epsilon))
        return bound

    @staticmethod
    def _epsilon(epsilon: float | None, default: float) -> float:
        epsilon = default if epsilon is None else float(epsilon)
        if not (math.isfinite(epsilon) and epsilon > 0.0):
            raise ValueError(f"bound epsilon must be a positive finite number, got {epsilon!r}")
        return epsilon

    def rho(self, step: int) -> np.ndarray:
        """Half-widths ρ(k) (6,) in the order of DIMS."""
        return self.epsilon * self._unit_rho[self.reference.check_step(step)]

    def centre(self, step: int) -> np.ndarray:
        """Centre c(k) (6,) (read-only view)."""
        return self._centre[self.reference.check_step(step)]

    def check(self, s_G: np.ndarray, step: int) -> BoundCheck:
        """Is the CoM state s_G = [x, y, z, ẋ, ẏ, ż] inside at control step ``step``?"""
        self.reference.check_step(step)
        ok = np.abs(np.subtract(s_G, self._centre[step])) < self.epsilon * self._unit_rho[step]
        if ok.all():
            return _INSIDE
        return BoundCheck(False, tuple(d for d, o in zip(DIMS, ok.tolist()) if not o))

    def nearest(self, s_G: np.ndarray, lo: int, hi: int) -> int:
        """The step k in [lo, hi] (clipped to the reference) whose centre is nearest s_G in the bound's
        own norm, max over the dimensions of |s_G − c(k)| / ρ(k) (an unbounded dimension counts 0);
        ties go to the earliest step."""
        lo, hi = max(0, int(lo)), min(self.reference.n_steps - 1, int(hi))
        unit = self._unit_rho[lo:hi + 1]
        with np.errstate(invalid="ignore"):
            distance = np.where(np.isinf(unit), 0.0, np.abs(np.subtract(s_G, self._centre[lo:hi + 1])) / unit)
        return lo + int(np.argmin(np.nan_to_num(distance, nan=np.inf).max(axis=1)))

    def contains(self, states: np.ndarray, steps: np.ndarray) -> np.ndarray:
        """Vectorised membership: states (B, 6), steps (B,) → (B,) bool."""
        steps = np.asarray(steps)
        outside = (steps < 0) | (steps >= self.reference.n_steps)
        if outside.any():
            self.reference.check_step(int(steps[outside].flat[0]))
        return np.all(np.abs(np.asarray(states) - self._centre[steps]) < self.epsilon * self._unit_rho[steps], axis=-1)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(epsilon={self.epsilon:g}, speed={self.reference.speed:g})"


class SlipBound(_Bound):
    """B: ρ = ε·[∞, r0/2, r0/4, Δẋ_S, Δż_S/2, Δż_S/2] around the SLIP state s_S(k)."""

    kind = "slip"
    default_epsilon = 0.75

    def __init__(self, reference: SlipReference, epsilon: float | None = default_epsilon):
        eps = self._epsilon(epsilon, self.default_epsilon)
        r0 = reference.params.r0
        dx, dz = reference.delta_xdot, reference.delta_zdot
        inf = np.full_like(dx, np.inf)
        unit = np.stack([inf, np.full_like(dx, r0 / 2), np.full_like(dx, r0 / 4), dx, dz / 2, dz / 2], axis=1)
        super().__init__(reference, eps, reference.state, unit)


class ConstBound(_Bound):
    """B_const: |y| < ε·r0/2 and |ẋ − ẋ_des| < ε·Δẋ_S; every other dimension unbounded."""

    kind = "const"
    default_epsilon = 2.0

    def __init__(self, reference: SlipReference, epsilon: float | None = default_epsilon):
        eps = self._epsilon(epsilon, self.default_epsilon)
        n, r0 = reference.n_steps, reference.params.r0
        centre = np.zeros((n, 6))
        centre[:, 3] = reference.speed
        unit = np.full((n, 6), np.inf)
        unit[:, 1] = r0 / 2
        unit[:, 3] = reference.delta_xdot
        super().__init__(reference, eps, centre, unit)


_KINDS = {cls.kind: cls for cls in (SlipBound, ConstBound)}


def make_bound(kind: str, reference: SlipReference, epsilon: float | None = None) -> SlipBound | ConstBound:
    """Bound of ``kind`` ("slip" or "const"); epsilon None takes the kind's default (0.75, 2.0)."""
    try:
        cls = _KINDS[kind]
    except (KeyError, TypeError):
        raise ValueError(f"unknown bound kind {kind!r}; valid kinds: {', '.join(map(repr, _KINDS))}") from None
    return cls(reference, epsilon)
