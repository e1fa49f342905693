"""Plots of the SLIP reference gait and its space-time bound (matplotlib, Agg canvas)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from symslip.slip import ConstBound, SlipBound, SlipReference


def plot_reference(
    reference: SlipReference, bound: SlipBound | ConstBound, path: str | Path, cycles: int = 3
) -> Path:
    """Save a PNG: (left) CoM path x–z over ``cycles`` gait cycles with the bound's z band
    shaded and flight (grey) / stance (yellow) marked, control-rate samples as dots, like the
    paper's Fig. 3; (right) ground reaction force over one stance, normalised by m·g.
    """
    if cycles < 1:
        raise ValueError(f"cycles must be ≥ 1, got {cycles}")
    gait = reference.gait
    p = gait.params
    t = np.linspace(0.0, cycles * gait.period, 400 * cycles)
    s = gait.state(t)
    x, z = s[:, 0], s[:, 2]
    rho_z = float(bound.rho(0)[2])

    fig = Figure(figsize=(12, 4.2), layout="constrained")
    ax, ax_f = fig.subplots(1, 2, width_ratios=(2.2, 1))
    for c in range(cycles):
        x_lo, x_td, x_end = gait.state(c * gait.period + np.array([0.0, gait.flight_time, gait.period]))[:, 0]
        ax.axvspan(min(x_lo, x_td), max(x_lo, x_td), color="0.85", lw=0, label="flight" if c == 0 else None)
        ax.axvspan(min(x_td, x_end), max(x_td, x_end), color="gold", alpha=0.35, lw=0, label="stance" if c == 0 else None)
    if np.isfinite(rho_z):
        ax.fill_between(x, z - rho_z, z + rho_z, color="tab:blue", alpha=0.2, lw=0, label=f"bound ±ρ_z (ε={bound.epsilon:g})")
        note = ""
    else:
        note = " — z is not bounded by this bound"
    ax.plot(x, z, color="tab:blue", lw=2, label="SLIP CoM")
    k = reference.t <= cycles * gait.period
    ax.plot(reference.state[k, 0], reference.state[k, 2], ".", ms=3, color="k", label=f"control steps (dt={reference.dt:g} s)")
    ax.axhline(p.r0, color="0.4", ls=":", lw=1, label="r0")
    ax.set(xlabel="x [m]", ylabel="z [m]", title=f"SLIP reference, {reference.speed:g} m/s ({type(bound).__name__}){note}")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), fontsize=8, ncols=5)

    ts = np.linspace(gait.flight_time, gait.period, 400, endpoint=False)
    f = gait.grf(ts) / (p.mass * p.g)
    ax_f.plot(ts - gait.flight_time, f[:, 1], label="F_z / mg")
    ax_f.plot(ts - gait.flight_time, f[:, 0], label="F_x / mg")
    ax_f.axhline(0.0, color="0.4", lw=0.8)
    ax_f.set(xlabel="time in stance [s]", ylabel="GRF / mg", title=f"GRF over stance (k = {p.k:.0f} N/m)")
    ax_f.legend(fontsize=8)

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    return path
