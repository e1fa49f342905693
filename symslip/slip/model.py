"""Spring-Loaded Inverted Pendulum (SLIP): parameters and the dynamics of one step.

A point mass ``m`` on a massless spring leg of rest length ``r0`` and stiffness

    k = n_stance_legs · k_rel · m·g / r0.

Sagittal plane, x forward, z up, ground at z = 0.

Angle convention: the leg angle θ is measured from the vertical, positive when the foot is
*ahead* of the mass along +x. With the foot at ``x_f`` the mass is at

    x = x_f − r·sin θ,    z = r·cos θ.

Flight (ballistic, solved in closed form):  ẍ = 0,  z̈ = −g.
Touch-down: the leg, held at θ_td during flight, reaches the ground, i.e. z = r0·cos θ_td
while descending; the foot is then placed at x_f = x_td + r0·sin θ_td.
Stance, in polar coordinates about the foot (Lagrangian
L = ½m(ṙ² + r²θ̇²) − m·g·r·cos θ − ½k(r − r0)²):

    r̈ = r·θ̇² − g·cos θ + (k/m)(r0 − r),
    θ̈ = (g·sin θ − 2·ṙ·θ̇) / r.

Lift-off: the spring returns to its rest length, r = r0 with ṙ > 0. Both phases conserve
E = ½m(ẋ² + ż²) + m·g·z + ½k(r0 − r)² (spring term in stance only).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Integral, Real

import numpy as np
from scipy.integrate import OdeSolution, solve_ivp

__all__ = ["SlipParams", "StanceResult", "integrate_stance", "polar_to_cartesian"]

RTOL = 1e-10
ATOL = 1e-12


@dataclass(frozen=True)
class SlipParams:
    """Scalar SLIP parameters of a robot.

    mass [kg], r0 = hip height = leg rest length [m], n_stance_legs = legs on the ground
    together in a stance (1 for a biped, 2 for a trotting quadruped), k_rel = relative
    stiffness k·r0/(n·m·g) (10.7 after Full & Farley), g [m/s²].
    """

    mass: float
    r0: float
    n_stance_legs: int
    k_rel: float = 10.7
    g: float = 9.81

    def __post_init__(self) -> None:
        for name in ("mass", "r0", "k_rel", "g"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, Real) or not (
                math.isfinite(value) and value > 0
            ):
                raise ValueError(f"SlipParams.{name} must be a positive finite number, got {value!r}")
        n = self.n_stance_legs
        if isinstance(n, bool) or not isinstance(n, Integral) or n < 1:
            raise ValueError(f"SlipParams.n_stance_legs must be a positive integer, got {n!r}")

    @property
    def k(self) -> float:
        """Total leg stiffness k = n_stance_legs · k_rel · m·g / r0 [N/m]."""
        return self.n_stance_legs * self.k_rel * self.mass * self.g / self.r0

    @property
    def omega(self) -> float:
        """Natural angular frequency of the spring-mass, √(k/m) [rad/s]."""
        return math.sqrt(self.k / self.mass)


@dataclass(frozen=True)
class StanceResult:
    """One stance phase from touch-down (t = 0) to lift-off (t = duration).

    ``solution`` is the dense polar solution (r, θ, ṙ, θ̇)(t) (None unless requested);
    ``liftoff`` the polar state at lift-off.
    """

    duration: float
    liftoff: np.ndarray
    solution: OdeSolution | None


def _stance_rhs(k_over_m: float, r0: float, g: float):
    def rhs(_t: float, s: np.ndarray) -> list[float]:
        r, th, rd, thd = s
        return [
            rd,
            thd,
            r * thd * thd - g * math.cos(th) + k_over_m * (r0 - r),
            (g * math.sin(th) - 2.0 * rd * thd) / r,
        ]

    return rhs


def integrate_stance(
    params: SlipParams, theta_td: float, xdot_td: float, zdot_td: float, *, dense: bool = False
) -> StanceResult | None:
    """Integrate a stance from touch-down at leg angle θ_td with CoM velocity (ẋ, ż).

    Initial polar state: r = r0, ṙ = −ẋ·sin θ + ż·cos θ, θ̇ = −(ẋ·cos θ + ż·sin θ)/r0.
    Ends at the lift-off event r = r0 (ṙ > 0). Returns None when the mass does not vault
    forward (ẋ_td > 0) to a lift-off: it stops moving forward (event ẋ = 0), reaches the ground
    (event z = r·cos θ = 0) or the spring stays compressed for 20 natural half-periods.
    """
    r0, g = params.r0, params.g
    s, c = math.sin(theta_td), math.cos(theta_td)
    y0 = [r0, theta_td, -xdot_td * s + zdot_td * c, -(xdot_td * c + zdot_td * s) / r0]

    def liftoff(_t: float, y: np.ndarray) -> float:
        return y[0] - r0

    liftoff.terminal, liftoff.direction = True, 1.0

    def ground(_t: float, y: np.ndarray) -> float:
        return y[0] * math.cos(y[1])

    ground.terminal, ground.direction = True, -1.0

    def stall(_t: float, y: np.ndarray) -> float:
        return -y[2] * math.sin(y[1]) - y[0] * y[3] * math.cos(y[1])

    stall.terminal, stall.direction = True, -1.0

    sol = solve_ivp(
        _stance_rhs(params.k / params.mass, r0, g),
        (0.0, 20.0 * math.pi / params.omega),
        y0,
        method="DOP853",
        rtol=RTOL,
        atol=ATOL,
        events=(liftoff, ground, stall),
        dense_output=dense,
    )
    if sol.status != 1 or sol.t_events[0].size == 0:
        return None
    return StanceResult(float(sol.t_events[0][0]), np.array(sol.y_events[0][0]), sol.sol)


def polar_to_cartesian(polar: np.ndarray, foot_x: float | np.ndarray = 0.0) -> np.ndarray:
    """Map polar states (r, θ, ṙ, θ̇) (shape (4, ...)) to [x, z, ẋ, ż] (shape (4, ...)).

    x = x_f − r·sin θ, z = r·cos θ, ẋ = −ṙ·sin θ − r·θ̇·cos θ, ż = ṙ·cos θ − r·θ̇·sin θ.
    """
    r, th, rd, thd = polar
    s, c = np.sin(th), np.cos(th)
    return np.stack([foot_x - r * s, r * c, -rd * s - r * thd * c, rd * c - r * thd * s])
