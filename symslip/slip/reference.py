"""SLIP reference trajectory sampled at the control rate.

Step k is time t_k = k·dt; k = 0 is the lift-off that starts gait cycle 0, at x = 0. Cycles
(flight then stance) are tiled with x advancing by the stride each period, so the gait phase
φ rises linearly 0→π over each flight and π→2π over each stance. The reference covers
``horizon_s`` seconds (steps 0 … n_steps − 1, n_steps = ⌊horizon_s/dt⌋ + 1); indexing past it
raises IndexError — build it with a longer horizon instead. All arrays are read-only, computed
once at construction from the gait's dense stance solution; built references are cached.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .gait import DEFAULT_APEX_HEIGHT, SlipGait, _solve_orbit, gait_speed_range, periodic_gait
from .model import SlipParams

__all__ = ["DEFAULT_HORIZON_S", "SlipReference", "clear_reference_cache", "reference", "reference_cache_info"]

DEFAULT_HORIZON_S = 20.0


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class SlipReference:
    """Reference arrays at the control rate (N = n_steps rows).

    state (N, 6) = [x, y, z, ẋ, ẏ, ż] (y = ẏ = 0); phase (N,) φ ∈ [0, 2π); cycle (N,) int;
    in_stance (N,) bool; delta_xdot, delta_zdot (N,) = max − min of ẋ, ż over the current
    cycle; grf (N, 2) = [F_x, F_z] [N], zero in flight; t (N,) = k·dt.
    """

    gait: SlipGait
    dt: float
    t: np.ndarray
    state: np.ndarray
    phase: np.ndarray
    cycle: np.ndarray
    in_stance: np.ndarray
    delta_xdot: np.ndarray
    delta_zdot: np.ndarray
    grf: np.ndarray

    @property
    def params(self) -> SlipParams:
        return self.gait.params

    @property
    def speed(self) -> float:
        """Target (signed) cycle-mean forward speed ẋ_des [m/s]."""
        return self.gait.speed

    @property
    def n_steps(self) -> int:
        return self.t.shape[0]

    @property
    def horizon_s(self) -> float:
        return float(self.t[-1])

    def __len__(self) -> int:
        return self.n_steps

    def check_step(self, step: int) -> int:
        """Return ``step`` if 0 ≤ step < n_steps, else raise IndexError."""
        if not 0 <= step < self.t.shape[0]:
            raise IndexError(
                f"step {step} is outside the SLIP reference (steps 0..{self.t.shape[0] - 1}, "
                f"{self.horizon_s:g} s at dt = {self.dt:g} s); build it with a larger horizon_s"
            )
        return step

    def state_at(self, step: int) -> np.ndarray:
        """s_S at ``step``: [x, y, z, ẋ, ẏ, ż] (read-only view)."""
        return self.state[self.check_step(step)]

    def phase_at(self, step: int) -> float:
        """Gait phase φ at ``step``."""
        return float(self.phase[self.check_step(step)])

    def in_stance_at(self, step: int) -> bool:
        return bool(self.in_stance[self.check_step(step)])

    def grf_at(self, step: int) -> np.ndarray:
        """Ground reaction force [F_x, F_z] at ``step`` (read-only view)."""
        return self.grf[self.check_step(step)]


@lru_cache(maxsize=32)
def _build(
    params: SlipParams, speed: float, dt: float, horizon_s: float, gait_options: tuple[tuple[str, float], ...]
) -> SlipReference:
    gait = periodic_gait(params, speed, **dict(gait_options))
    n = int(math.floor(horizon_s / dt + 1e-9)) + 1
    t = np.arange(n) * dt
    return SlipReference(
        gait=gait,
        dt=dt,
        t=_frozen(t),
        state=_frozen(gait.state(t)),
        phase=_frozen(gait.phase(t)),
        cycle=_frozen(gait.cycle(t)),
        in_stance=_frozen(gait.in_stance(t)),
        delta_xdot=_frozen(np.full(n, gait.delta_xdot)),
        delta_zdot=_frozen(np.full(n, gait.delta_zdot)),
        grf=_frozen(gait.grf(t)),
    )


def reference(
    params: SlipParams, speed: float, dt: float, horizon_s: float = DEFAULT_HORIZON_S, **gait_kwargs: float
) -> SlipReference:
    """SLIP reference for the (signed) target speed at control period ``dt`` [s].

    ``gait_kwargs`` go to :func:`periodic_gait` (``apex_height``). Cached per (params, speed,
    dt, horizon_s, gait options with defaults filled in): repeated calls return the same
    object. Raises NoGaitError where no gait exists, ValueError for a bad dt or horizon.
    """
    dt, horizon_s = float(dt), float(horizon_s)
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be a positive finite number of seconds, got {dt!r}")
    if not (math.isfinite(horizon_s) and horizon_s >= 0.0):
        raise ValueError(f"horizon_s must be a finite number of seconds ≥ 0, got {horizon_s!r}")
    options = {"apex_height": DEFAULT_APEX_HEIGHT, **gait_kwargs}
    return _build(params, float(speed), dt, horizon_s, tuple(sorted(options.items())))


def clear_reference_cache() -> None:
    """Forget built references and solved gaits (for cold-start timing)."""
    _build.cache_clear()
    _solve_orbit.cache_clear()
    gait_speed_range.cache_clear()


def reference_cache_info() -> tuple[int, int, int, int]:
    """functools cache statistics of built references (hits, misses, maxsize, currsize)."""
    return _build.cache_info()
