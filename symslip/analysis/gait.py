"""Gait properties of recorded rollouts: cost of transport, periodicity, limb coordination,
centroidal velocities over the gait cycle, and their spread across training seeds.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

G = 9.81


def cost_of_transport(power: np.ndarray, dt: float, mass: float, distance: float, g: float = G) -> float:
    """Dimensionless CoT = ∫ P dt / (m g d) with P = Σ_i |τ_i q̇_i| the positive mechanical power."""
    if distance <= 0:
        return float("inf")
    return float(np.sum(power) * dt / (mass * g * distance))


def autocorrelation(x: np.ndarray, lag: int) -> float:
    """Normalised autocorrelation of a 1-D signal at an integer lag (1: periodic at that lag)."""
    x = np.asarray(x, dtype=float)
    if lag <= 0 or lag >= len(x) - 1:
        raise ValueError(f"lag {lag} must be in 1..{len(x) - 2} for a signal of {len(x)} samples")
    a, b = x[:-lag] - x[:-lag].mean(), x[lag:] - x[lag:].mean()
    den = np.sqrt(np.sum(a * a) * np.sum(b * b))
    return float(np.sum(a * b) / den) if den > 1e-12 else 1.0


def periodicity(signals: dict[str, np.ndarray], dt: float, period: float) -> dict[str, float]:
    """Autocorrelation of each signal at the lag of one SLIP period (per signal name)."""
    lag = max(1, int(round(period / dt)))
    return {name: autocorrelation(x, lag) for name, x in signals.items()}


@dataclass(frozen=True)
class Coordination:
    """Pairwise correlation of foot-contact signals and the gait it indicates."""

    correlations: dict[str, float]
    gait: str


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    a, b = a - a.mean(), b - b.mean()
    den = np.sqrt(np.sum(a * a) * np.sum(b * b))
    return float(np.sum(a * b) / den) if den > 1e-12 else 0.0


def limb_coordination(contacts: np.ndarray, feet: tuple[str, ...], threshold: float = 0.5) -> Coordination:
    """Classify a gait from foot contacts (T × n_feet, values in {0, 1}).

    Bipeds: ``alternating`` when the two feet are anti-correlated (< −threshold), ``hopping`` when
    correlated. Quadrupeds (feet FL, FR, HL, HR): the leg pair moving together most strongly —
    diagonals (``trot``), lateral pairs (``pace``), front/hind pairs (``bound``), all (``pronk``).
    """
    c = np.asarray(contacts, dtype=float)
    if c.ndim != 2 or c.shape[1] != len(feet):
        raise ValueError(f"contacts must be (T, {len(feet)}), got {c.shape}")
    idx = {f: i for i, f in enumerate(feet)}
    pair = lambda a, b: _corr(c[:, idx[a]], c[:, idx[b]])  # noqa: E731
    if len(feet) == 2:
        r = pair(*feet)
        gait = "alternating" if r < -threshold else "hopping" if r > threshold else "irregular"
        return Coordination({f"{feet[0]}-{feet[1]}": r}, gait)
    if set(feet) != {"FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"}:
        raise ValueError(f"quadruped coordination expects FL/FR/HL/HR feet, got {feet}")
    corr = {
        "diagonal": 0.5 * (pair("FL_FOOT", "HR_FOOT") + pair("FR_FOOT", "HL_FOOT")),
        "lateral": 0.5 * (pair("FL_FOOT", "HL_FOOT") + pair("FR_FOOT", "HR_FOOT")),
        "front_hind": 0.5 * (pair("FL_FOOT", "FR_FOOT") + pair("HL_FOOT", "HR_FOOT")),
    }
    if min(corr.values()) > threshold:
        gait = "pronk"
    else:
        best = max(corr, key=corr.get)
        gait = {"diagonal": "trot", "lateral": "pace", "front_hind": "bound"}[best] if corr[best] > threshold else "irregular"
    return Coordination(corr, gait)


def stride_period(contacts: np.ndarray, dt: float, min_airborne: float = 0.04) -> float | None:
    """Mean time between successive touch-downs of the same foot (contacts: T × n_feet in {0, 1}),
    averaged over the feet that touch down at least twice; None when none does. A touch-down counts
    only after the foot was off the ground for ``min_airborne`` seconds: shorter gaps are contact
    chatter within one stance (bounces of a few control steps), not new steps."""
    c = np.asarray(contacts, dtype=float) > 0.5
    gap = max(1, int(round(min_airborne / dt)))
    periods = []
    for foot in c.T:
        air = 0
        touchdowns = []
        for t, on in enumerate(foot):
            if on and air >= gap:  # a touch-down after a long enough flight of this foot
                touchdowns.append(t)
            air = 0 if on else air + 1
        if len(touchdowns) >= 2:
            periods.append(np.diff(touchdowns).mean() * dt)
    return float(np.mean(periods)) if periods else None


def phase_binned(values: np.ndarray, phase: np.ndarray, bins: int = 20) -> dict[str, np.ndarray]:
    """Mean and std of each column of ``values`` (T × d) over gait-phase bins of [0, 2π) (Fig. 5)."""
    values = np.asarray(values, dtype=float)
    edges = np.linspace(0.0, 2 * np.pi, bins + 1)
    k = np.clip(np.digitize(np.mod(phase, 2 * np.pi), edges) - 1, 0, bins - 1)
    mean = np.full((bins, values.shape[1]), np.nan)
    std = np.full((bins, values.shape[1]), np.nan)
    for b in range(bins):
        sel = values[k == b]
        if len(sel):
            mean[b], std[b] = sel.mean(0), sel.std(0)
    return {"phase": 0.5 * (edges[:-1] + edges[1:]), "mean": mean, "std": std}


def across_seeds(per_seed: list[dict[str, float]]) -> dict[str, dict[str, float]]:
    """Mean, std and variance of each scalar gait property across seeds."""
    keys = sorted(set().union(*per_seed)) if per_seed else []
    out = {}
    for key in keys:
        vals = np.array([d[key] for d in per_seed if key in d and np.isfinite(d[key])], dtype=float)
        if len(vals):
            out[key] = {"mean": float(vals.mean()), "std": float(vals.std()), "var": float(vals.var()), "n": len(vals)}
    return out
