"""Periodic SLIP running gait at a target (signed) cycle-mean forward speed.

Free parameter: the apex height, ``apex_height`` in units of r0 (default 1.05, i.e. the CoM
peaks 5 % above the hip height). It gives both robots an aerial run at their speeds (duty
factor ≈ 0.45–0.6, flight ≥ 0.1 s, i.e. ≥ 20 control steps at 200 Hz) with a vertical velocity
swing large enough for a usable bound; 1.0 would make the flight vanish at low speed.

Solution: for an apex state (z_a, ẋ_a) the apex-to-apex return map is
flight (ż_td = −√(2g(z_a − r0·cos θ_td)), ẋ_td = ẋ_a) → stance → flight to the next apex
z_a' = z_lo + ż_lo²/(2g). By energy conservation z_a' = z_a ⇔ ẋ_a' = ẋ_a, so the fixed point
is the root in θ_td of z_a'(θ_td) − z_a. Of the (usually two) roots only the one where the mass
vaults over the foot (θ_lo < 0, ẋ > 0 throughout) is a gait; the other bounces back. The apex
speed ẋ_a is then chosen (outer root) so that the cycle-mean speed stride/period equals the
target. A negative speed gives the exact mirror image (x → −x, ẋ → −ẋ, θ_td → −θ_td).

One gait cycle starts at lift-off: flight of duration T_f (lift-off → apex → touch-down),
then stance of duration T_s (touch-down → lift-off); period T = T_f + T_s, duty factor T_s/T.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy.integrate import OdeSolution
from scipy.optimize import brentq

from .model import SlipParams, StanceResult, integrate_stance, polar_to_cartesian

__all__ = [
    "DEFAULT_APEX_HEIGHT",
    "NoGaitError",
    "SlipGait",
    "gait_speed_range",
    "gait_summary",
    "periodic_gait",
]

DEFAULT_APEX_HEIGHT = 1.05
_THETA_MIN, _THETA_MAX = 1e-4, 1.5  # rad; touch-down angles searched
_N_EXTREMA = 4001  # stance samples used for the velocity ranges Δẋ_S, Δż_S


class NoGaitError(ValueError):
    """No periodic SLIP running gait exists for the requested speed and parameters."""


class _NoRoot(Exception):
    """Internal: the inner or outer root search failed."""


@dataclass(frozen=True)
class _Step:
    """One apex-to-apex step from apex (z_a, ẋ_a) with touch-down angle θ_td (forward run)."""

    theta_td: float
    residual: float  # z_a' − z_a
    stance: StanceResult
    stride: float
    period: float


def _step(params: SlipParams, z_apex: float, v_apex: float, theta: float, dense: bool = False) -> _Step | None:
    """Apex → touch-down → stance → next apex; None unless the mass vaults forward to lift-off.

    The residual z_a' − z_a = z_lo + ż_lo·|ż_lo|/(2g) − z_a is continuous in θ_td.
    """
    g, r0 = params.g, params.r0
    drop = z_apex - r0 * math.cos(theta)
    if drop <= 0.0:
        return None
    t_down = math.sqrt(2.0 * drop / g)
    st = integrate_stance(params, theta, v_apex, -g * t_down, dense=dense)
    if st is None:
        return None
    x_lo, z_lo, xd_lo, zd_lo = polar_to_cartesian(st.liftoff)
    t_up = max(zd_lo, 0.0) / g
    return _Step(
        theta_td=theta,
        residual=z_lo + zd_lo * abs(zd_lo) / (2.0 * g) - z_apex,
        stance=st,
        stride=v_apex * t_down + r0 * math.sin(theta) + x_lo + xd_lo * t_up,
        period=t_down + st.duration + t_up,
    )


def _touchdown_root(params: SlipParams, z_apex: float, v_apex: float, guess: float | None) -> _Step:
    """Primary forward root θ_td of z_a'(θ_td) = z_a.

    The residual grows with θ_td (a steeper leg brakes more and throws the mass higher) until
    the leg is so steep that the mass stalls. From ``guess`` (default: the leg sweep of a
    symmetric stance lasting π/ω), first lowered (÷1.2) until the mass vaults over the foot, walk
    geometrically (steps growing ×1.05, ×1.1, … up to ×1.5, shortened where they leave the
    forward region) to a sign change and refine with Brent's method.
    """
    if guess is None:
        guess = math.asin(min(0.99, v_apex * math.pi / params.omega / (2.0 * params.r0)))
    guess = min(guess, _THETA_MAX)

    def f(theta: float) -> float:
        step = _step(params, z_apex, v_apex, theta)
        if step is None:
            raise _NoRoot
        return step.residual

    here = _step(params, z_apex, v_apex, guess)
    while here is None:
        guess /= 1.2
        if guess < _THETA_MIN:
            raise _NoRoot
        here = _step(params, z_apex, v_apex, guess)
    factor = 1.05 if here.residual < 0.0 else 1.0 / 1.05
    while True:
        theta = here.theta_td * factor
        nxt = _step(params, z_apex, v_apex, theta) if _THETA_MIN <= theta <= _THETA_MAX else None
        if nxt is None:  # stepped out of the searched or forward region: shorten the step
            if abs(math.log(factor)) < 1e-4:
                raise _NoRoot
            factor = math.sqrt(factor)
            continue
        if nxt.residual * here.residual <= 0.0:
            lo, hi = sorted((here.theta_td, nxt.theta_td))
            break
        here, factor = nxt, factor ** min(2.0, math.log(1.5) / abs(math.log(factor)))
    theta = brentq(f, lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)
    return _step(params, z_apex, v_apex, theta)


@dataclass(frozen=True)
class _Orbit:
    """Forward (+x) periodic orbit; SlipGait mirrors it for negative speeds."""

    apex_height: float
    apex_speed: float
    theta_td: float
    stance: OdeSolution
    stance_time: float
    flight_time: float
    liftoff: tuple[float, float, float]  # z, ẋ, ż at lift-off
    foot_x: float  # foot position relative to the lift-off x that starts the cycle
    stride: float
    residual: float
    min_stance_xdot: float
    delta_xdot: float
    delta_zdot: float


def _orbit_from_root(params: SlipParams, z_apex: float, v_apex: float, theta: float) -> _Orbit:
    g, r0 = params.g, params.r0
    step = _step(params, z_apex, v_apex, theta, dense=True)
    st = step.stance
    _, z_lo, xd_lo, zd_lo = (float(v) for v in polar_to_cartesian(st.liftoff))
    # cycle starts at this lift-off: up to the apex, down to z = r0 cos θ_td
    flight = (zd_lo + math.sqrt(zd_lo**2 + 2.0 * g * (z_lo - r0 * math.cos(theta)))) / g
    foot_x = xd_lo * flight + r0 * math.sin(theta)
    z_next = z_lo + zd_lo**2 / (2.0 * g)
    tt = np.linspace(0.0, st.duration, _N_EXTREMA)
    _, _, xd, zd = polar_to_cartesian(st.solution(tt))
    xd_all = np.concatenate([xd, [xd_lo]])
    zd_all = np.concatenate([zd, [zd_lo, zd_lo - g * flight]])
    return _Orbit(
        apex_height=z_apex,
        apex_speed=v_apex,
        theta_td=theta,
        stance=st.solution,
        stance_time=st.duration,
        flight_time=flight,
        liftoff=(z_lo, xd_lo, zd_lo),
        foot_x=foot_x,
        stride=foot_x - r0 * math.sin(float(st.liftoff[1])),
        residual=float(np.hypot(z_next - z_apex, xd_lo - v_apex)),
        min_stance_xdot=float(xd.min()),
        delta_xdot=float(xd_all.max() - xd_all.min()),
        delta_zdot=float(zd_all.max() - zd_all.min()),
    )


@lru_cache(maxsize=64)
def _solve_orbit(params: SlipParams, speed: float, apex_height: float) -> _Orbit:
    """Periodic orbit with cycle-mean speed ``speed`` > 0 (raises _NoRoot)."""
    z_apex = apex_height * params.r0
    guess: list[float | None] = [None]

    def mean_speed_error(v: float) -> float:
        step = _touchdown_root(params, z_apex, v, guess[0])
        guess[0] = step.theta_td
        return step.stride / step.period - speed

    # the stance brakes, so the apex speed exceeds the mean speed: from it, find the first
    # feasible apex speed, then bracket upwards, bisecting back towards the last feasible apex
    # speed where no gait exists
    lo, bad = speed, None
    while True:
        try:
            f_lo = mean_speed_error(lo)
            break
        except _NoRoot:
            found = gait_speed_range(params, apex_height=apex_height)
            lo *= 1.1
            if found is None or not found[0] <= speed <= found[1] or lo > 2.0 * speed:
                raise
    if f_lo >= 0.0:
        raise _NoRoot  # the target is below the slowest gait
    while True:
        if bad is not None and bad - lo < 1e-9 * speed:
            raise _NoRoot  # the target is above the fastest gait
        hi = 1.1 * lo if bad is None else 0.5 * (lo + bad)
        try:
            if mean_speed_error(hi) >= 0.0:
                break
            lo = hi
        except _NoRoot:
            found = gait_speed_range(params, apex_height=apex_height)
            if found is None or speed > found[1]:
                raise
            bad = hi
    v_apex = brentq(mean_speed_error, lo, hi, xtol=1e-13 * speed, rtol=4 * np.finfo(float).eps)
    orbit = _orbit_from_root(params, z_apex, v_apex, _touchdown_root(params, z_apex, v_apex, guess[0]).theta_td)
    if orbit.min_stance_xdot <= 0.0 or orbit.liftoff[2] <= 0.0:
        raise _NoRoot  # the mass is sent backwards, or leaves the ground descending
    return orbit


@lru_cache(maxsize=16)
def gait_speed_range(params: SlipParams, *, apex_height: float = DEFAULT_APEX_HEIGHT) -> tuple[float, float] | None:
    """Approximate (min, max) |cycle-mean speed| [m/s] of forward periodic gaits, or None.

    Follows the touch-down root over apex speeds 0.01·√(g·r0)·1.5ⁿ (up to 100·√(g·r0)) and
    bisects (7 times) the apex speeds where the root appears and is lost. A minimum of 0 means
    gaits were found down to the slowest apex speed tried (hopping in place is their limit).
    """
    z_apex = apex_height * params.r0
    guess: list[float | None] = [None]
    means: list[float] = []

    def exists(v: float) -> bool:
        try:
            step = _touchdown_root(params, z_apex, v, guess[0])
        except _NoRoot:
            return False
        guess[0] = step.theta_td
        means.append(step.stride / step.period)
        return True

    v0 = 0.01 * math.sqrt(params.g * params.r0)
    grid = v0 * 1.5 ** np.arange(int(math.log(1e4) / math.log(1.5)) + 1)
    first = next((i for i, v in enumerate(grid) if exists(v)), None)
    if first is None:
        return None
    if first > 0:
        lo, hi = grid[first - 1], grid[first]
        for _ in range(7):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if exists(mid) else (mid, hi)
    slowest = 0.0 if first == 0 else min(means)
    lo, hi = grid[first], 1.5 * grid[first]
    while hi <= grid[-1] and exists(hi):
        lo, hi = hi, 1.5 * hi
    for _ in range(7):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if exists(mid) else (lo, mid)
    return slowest, max(means)


@dataclass(frozen=True)
class SlipGait:
    """One periodic SLIP gait cycle (lift-off → flight → touch-down → stance → lift-off).

    All quantities follow the signed ``speed``: for speed < 0 positions/velocities along x,
    ``touchdown_angle``, ``stride_length`` and ``foot_x`` are the mirror images of those of
    +|speed|. ``foot_x`` is the foot position relative to the x of the lift-off starting the
    cycle; the continuous trajectory is available for any time through :meth:`state` et al.
    (t = 0 is the lift-off of cycle 0 at x = 0; cycle c starts at x = c·stride_length).
    """

    params: SlipParams
    speed: float
    apex_height_rel: float
    touchdown_angle: float
    stance_time: float
    flight_time: float
    period: float
    apex_height: float
    apex_speed: float
    duty_factor: float
    delta_xdot: float
    delta_zdot: float
    mean_speed: float
    stride_length: float
    foot_x: float
    periodicity_residual: float
    _orbit: _Orbit = field(repr=False, compare=False)

    @property
    def apex_time(self) -> float:
        """Time of the flight apex after lift-off, ż_lo/g [s]."""
        return self._orbit.liftoff[2] / self.params.g

    @property
    def direction(self) -> float:
        """+1 running along +x, −1 along −x."""
        return math.copysign(1.0, self.speed)

    def _split(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        cycle = np.floor(t / self.period)
        tau = t - cycle * self.period
        # guard the tiling against rounding: τ ∈ [0, T)
        tau = np.clip(tau, 0.0, np.nextafter(self.period, 0.0))
        return cycle, tau

    def cycle(self, t: np.ndarray | float) -> np.ndarray:
        """Gait cycle index ⌊t/T⌋."""
        return self._split(np.asarray(t, dtype=float))[0].astype(np.int64)

    def in_stance(self, t: np.ndarray | float) -> np.ndarray:
        """True where the foot is on the ground (τ ≥ T_f within the cycle)."""
        return self._split(np.asarray(t, dtype=float))[1] >= self.flight_time

    def phase(self, t: np.ndarray | float) -> np.ndarray:
        """Gait phase φ ∈ [0, 2π): π·τ/T_f in flight, π + π·(τ − T_f)/T_s in stance."""
        tau = self._split(np.asarray(t, dtype=float))[1]
        flight = tau < self.flight_time
        return np.where(
            flight,
            math.pi * tau / self.flight_time,
            math.pi + math.pi * (tau - self.flight_time) / self.stance_time,
        )

    def _stance_polar(self, tau: np.ndarray) -> np.ndarray:
        return self._orbit.stance(tau - self.flight_time)

    def state(self, t: np.ndarray | float) -> np.ndarray:
        """CoM state [x, y, z, ẋ, ẏ, ż] at times t (shape t.shape + (6,)), y = ẏ = 0.

        Flight (τ < T_f): x = ẋ_lo·τ, z = z_lo + ż_lo·τ − g·τ²/2. Stance: the polar solution
        about the foot at x_f = foot_x, mapped by x = x_f − r·sin θ, z = r·cos θ.
        """
        t = np.asarray(t, dtype=float)
        cycle, tau = self._split(t.ravel())
        z_lo, xd_lo, zd_lo = self._orbit.liftoff
        g = self.params.g
        out = np.zeros((tau.size, 6))
        flight = tau < self.flight_time
        tf = tau[flight]
        out[flight, 0] = xd_lo * tf
        out[flight, 2] = z_lo + zd_lo * tf - 0.5 * g * tf * tf
        out[flight, 3] = xd_lo
        out[flight, 5] = zd_lo - g * tf
        stance = ~flight
        if stance.any():
            x, z, xd, zd = polar_to_cartesian(self._stance_polar(tau[stance]), self._orbit.foot_x)
            out[stance, 0], out[stance, 2], out[stance, 3], out[stance, 5] = x, z, xd, zd
        s = self.direction
        out[:, 0] = s * (out[:, 0] + cycle * self._orbit.stride)
        out[:, 3] *= s
        return out.reshape(t.shape + (6,))

    def grf(self, t: np.ndarray | float) -> np.ndarray:
        """Ground reaction force [F_x, F_z] [N] (shape t.shape + (2,)), zero in flight.

        F = k·(r0 − r)·(sin(−θ), cos θ) along the leg from the foot to the mass (x mirrored
        for negative speeds).
        """
        t = np.asarray(t, dtype=float)
        tau = self._split(t.ravel())[1]
        out = np.zeros((tau.size, 2))
        stance = tau >= self.flight_time
        if stance.any():
            r, th = self._stance_polar(tau[stance])[:2]
            f = self.params.k * (self.params.r0 - r)
            out[stance, 0] = -self.direction * f * np.sin(th)
            out[stance, 1] = f * np.cos(th)
        return out.reshape(t.shape + (2,))


def _no_gait(params: SlipParams, speed: float, apex_height: float, why: str) -> NoGaitError:
    found = gait_speed_range(params, apex_height=apex_height)
    if found is None:
        where = "no speed gave a gait for these parameters"
    else:
        where = f"gaits were found for {f'{found[0]:.3g} ≤' if found[0] else '0 <'} |speed| ≤ {found[1]:.3g} m/s"
    return NoGaitError(
        f"no periodic SLIP running gait for speed {speed!r} m/s ({why}; k = {params.k:.4g} N/m, "
        f"mass = {params.mass:.4g} kg, r0 = {params.r0:.4g} m, apex_height = {apex_height:g}·r0): "
        f"{where} (a different apex_height changes this range)"
    )


def periodic_gait(params: SlipParams, speed: float, *, apex_height: float = DEFAULT_APEX_HEIGHT) -> SlipGait:
    """Periodic SLIP running gait with cycle-mean forward speed ``speed`` [m/s] (signed).

    ``apex_height``: the free parameter, apex CoM height in units of r0.
    Raises NoGaitError (a ValueError) when no forward-running periodic gait exists.
    Solved orbits are cached per (params, |speed|, apex_height).
    """
    if not isinstance(params, SlipParams):
        raise TypeError(f"params must be SlipParams, got {type(params).__name__}")
    speed, apex_height = float(speed), float(apex_height)
    if not math.isfinite(speed):
        raise NoGaitError(f"speed must be a finite number of m/s, got {speed!r}")
    if not (math.isfinite(apex_height) and apex_height > 0.0):
        raise ValueError(f"apex_height must be a positive finite number (units of r0), got {apex_height!r}")
    if speed == 0.0:
        raise _no_gait(params, speed, apex_height, "a running gait needs a nonzero speed")
    try:
        orbit = _solve_orbit(params, abs(speed), apex_height)
    except _NoRoot:
        raise _no_gait(params, speed, apex_height, "no touch-down angle gives a forward periodic orbit") from None
    s = math.copysign(1.0, speed)
    period = orbit.flight_time + orbit.stance_time
    return SlipGait(
        params=params,
        speed=speed,
        apex_height_rel=apex_height,
        touchdown_angle=s * orbit.theta_td,
        stance_time=orbit.stance_time,
        flight_time=orbit.flight_time,
        period=period,
        apex_height=orbit.apex_height,
        apex_speed=s * orbit.apex_speed,
        duty_factor=orbit.stance_time / period,
        delta_xdot=orbit.delta_xdot,
        delta_zdot=orbit.delta_zdot,
        mean_speed=s * orbit.stride / period,
        stride_length=s * orbit.stride,
        foot_x=s * orbit.foot_x,
        periodicity_residual=orbit.residual,
        _orbit=orbit,
    )


def gait_summary(gait: SlipGait) -> dict[str, float]:
    """JSON-able figures of a gait (SI units, angles in rad)."""
    return {
        "k": float(gait.params.k),
        "touchdown_angle": float(gait.touchdown_angle),
        "stance_time": float(gait.stance_time),
        "flight_time": float(gait.flight_time),
        "period": float(gait.period),
        "apex_height": float(gait.apex_height),
        "duty_factor": float(gait.duty_factor),
        "delta_xdot": float(gait.delta_xdot),
        "delta_zdot": float(gait.delta_zdot),
        "mean_speed": float(gait.mean_speed),
        "periodicity_residual": float(gait.periodicity_residual),
    }
