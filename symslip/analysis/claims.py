"""The paper's claims, each checked against an experiment grid's trials.

A trial is summarised (by :func:`symslip.analysis.report.trial_summary`) as a dict with ``robot``,
``speed``, ``bound`` ("slip" | "const"), ``symmetry``, ``seed``, ``steps_to`` / ``wall_to`` (env steps
and seconds to the first mean deterministic evaluation of ``target`` steps, None when never),
``best_eval_length`` (the longest mean evaluation during training), ``eval_length`` (mean episode
length on fresh starts), ``cost_of_transport`` and ``gait`` (the
properties of :func:`symslip.analysis.report.gait_properties`, with its class under ``"gait"``). The
robustness claims read, for the cells of those trials, the committed robustness figures besides
(:data:`ROBUSTNESS_SUMMARY`).

Every check returns ``{"claim", "verdict", "evidence"}``, the verdict ``agrees``, ``disagrees`` or
``not measurable`` (the evidence then says what is missing). Sample complexity compares at equal env steps
(:func:`horizon`: a seed that reached the target after another compared seed stopped unreached counts as
not reached), with the median wall-clock to the target beside it. The thresholds that turn the paper's
words into numbers are the module constants below.
"""
from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np

CONSIDERABLY = 0.75
""""Symmetry reduces the sample complexity considerably": the symmetric median steps to the target
are at most this fraction of the non-symmetric median."""
SIMILAR = 1.25
""""Similar or better": a cost (steps to the target, cost of transport) at most this factor of the
other's, and a survival measure (fresh-start episode length) at least 1 / this factor."""
SPREAD_PROPERTIES = ("alternation_fraction", "flight_fraction", "double_support_fraction", "stride_period",
                     "com_height", "com_height_std", "xdot_std", "periodicity_own_z", "forward_speed")
"""Gait properties whose spread across seeds the last claim compares (limb coordination, CoM trajectory)."""
EXPECTED_GAIT = {"bolt": "run", "solo": "trot"}

ROBUSTNESS_SUMMARY = Path(__file__).resolve().parents[2] / "experiments/results/robustness/variants/summary.json"
"""The committed robustness figures the robustness claims read by default: ``{"rows": [...]}``, a row per
policy and point with ``robot``, ``speed``, ``bound``, ``symmetry``, ``seed``, ``perturbation``,
``magnitude``, ``episodes``, ``survived`` (episodes without a fall), ``kept`` (of the starts the policy
survived unperturbed, those it also survived perturbed; the unperturbed row's is its ``survived``) and
``speed_error`` (the survivors' mean forward speed minus the target, None without survivors)."""
ROBUSTNESS_FIELDS = ("robot", "speed", "bound", "symmetry", "seed", "perturbation", "magnitude", "episodes",
                     "survived", "kept", "speed_error")
LASTS = 0.75
"""A policy lasts when it survives at least this share of its unperturbed episodes at its target speed
(:data:`SPEED_TOLERANCE`); only lasting policies can show robustness (a policy that falls unperturbed has
nothing to keep under a push, one that stands still no gait)."""
SPEED_TOLERANCE = 0.2
"""A lasting policy's unperturbed survivors run at the target speed within this fraction of it."""
MIN_LASTING = 2
"""A variant's robustness is compared only where at least this many of its policies last."""
ROBUST_MARGIN = 0.05
""""More robust": the share of its unperturbed survivals a variant keeps under the perturbations (pooled
over its lasting policies and the points both variants were measured at) is at least this much higher
than the other's; "similar or better": at most this much lower."""

SYMMETRIC = ("loss+augment", "equivariant")
VERDICTS = ("agrees", "disagrees", "not measurable")


def _cells(rows: list[dict]) -> dict[tuple, dict[tuple, list[dict]]]:
    """(robot, speed) → (bound, symmetry) → the trials."""
    cells: dict = defaultdict(lambda: defaultdict(list))
    for r in rows:
        cells[(r["robot"], r["speed"])][(r["bound"], r["symmetry"])].append(r)
    return cells


def _bound_pairs(rows: list[dict]):
    """(cell, symmetry, SLIP-bound trials, constant-bound trials) wherever both bounds were run."""
    for cell, variants in sorted(_cells(rows).items()):
        for sym in ("none", *SYMMETRIC):
            slip, const = variants.get(("slip", sym)), variants.get(("const", sym))
            if slip and const:
                yield cell, sym, slip, const


def _symmetry_pairs(rows: list[dict]):
    """(cell, bound, symmetric variant, its trials, ``none``'s trials) wherever both were run."""
    for cell, variants in sorted(_cells(rows).items()):
        for bound in ("slip", "const"):
            base = variants.get((bound, "none"))
            for sym in SYMMETRIC:
                if base and variants.get((bound, sym)):
                    yield cell, bound, sym, variants[(bound, sym)], base


def horizon(*groups: list[dict]) -> float:
    """The env steps at which trials of ``groups`` compare at equal samples: the fewest env steps any of
    them trained without reaching the target (``trained_steps``; inf where every trial reached it or none
    says how long it trained). A trial that reached the target later than that counts as not reached."""
    short = [t.get("trained_steps") for g in groups for t in g if t["steps_to"] is None]
    known = [s for s in short if s is not None]
    return float(min(known)) if known else np.inf


BUDGET_FACTOR = 2.0
"""A cell's env-step budget is long enough when it is at least this factor of the env steps at which its slowest
SLIP-bound equivariant seed first reached the target (the slowest variant that learns gets as many again)."""


def budget_check(rows: list[dict]) -> list[dict]:
    """Per cell (robot, speed): the env steps at which its variants compare (:func:`horizon` over all its
    trials; inf when every trial reached the target), the slowest SLIP-bound equivariant seed's env steps to the
    target (None when none reached it), their ratio, and ``enough``: the ratio at least :data:`BUDGET_FACTOR`
    (None when either is unknown)."""
    out = []
    for cell, variants in sorted(_cells(rows).items()):
        at = horizon(*variants.values())
        reached = [t["steps_to"] for t in variants.get(("slip", "equivariant"), []) if t["steps_to"] is not None]
        slowest = max(reached, default=None)
        ratio = at / slowest if slowest and np.isfinite(at) else None
        out.append({"robot": cell[0], "speed": cell[1], "horizon": at, "slowest_equivariant": slowest,
                    "ratio": ratio, "enough": None if ratio is None else bool(ratio >= BUDGET_FACTOR)})
    return out


def _within(t: dict, at: float) -> bool:
    return t["steps_to"] is not None and t["steps_to"] <= at


def _median_steps(trials: list[dict], at: float = np.inf) -> float:
    """Median env steps to the target over the seeds, a seed that did not reach it within ``at`` env
    steps counting as infinite."""
    return float(np.median([t["steps_to"] if _within(t, at) else np.inf for t in trials]))


def _median_wall(trials: list[dict], at: float = np.inf) -> float:
    """Median training wall-clock [s] to the target of the seeds that reached it within ``at`` (nan: none)."""
    walls = [t["wall_to"] for t in trials if _within(t, at) and t.get("wall_to") is not None]
    return float(np.median(walls)) if walls else float("nan")


def _reached(trials: list[dict], at: float = np.inf) -> str:
    return f"{sum(_within(t, at) for t in trials)}/{len(trials)}"


def _share(trials: list[dict], at: float = np.inf) -> float:
    return sum(_within(t, at) for t in trials) / len(trials)


def _k(steps: float) -> str:
    return "never" if not np.isfinite(steps) else f"{steps / 1e3:.0f}k"


def _at(at: float) -> str:
    """Evidence prefix naming the equal-sample horizon."""
    return f"within {_k(at)} env steps, " if np.isfinite(at) else ""


def _wall(trials: list[dict], at: float) -> str:
    """The median wall-clock beside a finite median of env steps."""
    w = _median_wall(trials, at)
    return f" ({w / 60:.1f} min)" if np.isfinite(w) and np.isfinite(_median_steps(trials, at)) else ""


def _mean(trials: list[dict], key: str) -> float:
    vals = [v for t in trials if (v := (t["gait"].get(key) if key in t["gait"] else t.get(key))) is not None
            and np.isfinite(v)]
    return float(np.mean(vals)) if vals else float("nan")


def _cell_name(cell: tuple) -> str:
    return f"{cell[0]} {cell[1]:g}"


def _verdict(checks: list[bool], evidence: list[str], claim: str, missing: str) -> dict:
    if not checks:
        return {"claim": claim, "verdict": "not measurable", "evidence": missing}
    return {"claim": claim, "verdict": "agrees" if all(checks) else "disagrees", "evidence": "; ".join(evidence)}


def symmetry_survives_better(rows: list[dict]) -> dict:
    """Exploiting symmetry gives higher and faster survival in every variant: per cell and bound,
    each symmetric variant reaches the target in at least as many seeds as ``none``, and its median
    steps to it are no more than ``none``'s; where neither reaches it in any seed, its mean best
    evaluation length is at least ``none``'s."""
    claim = "Exploiting symmetry gives higher and faster survival in every variant"
    checks, evidence = [], []
    for cell, bound, sym, other, base in _symmetry_pairs(rows):
        at = horizon(other, base)
        if _share(other, at) == _share(base, at) == 0:  # neither reached it: survival is the longest evaluation
            b_sym, b_none = _mean(other, "best_eval_length"), _mean(base, "best_eval_length")
            checks.append(bool(b_sym >= b_none))
            evidence.append(f"{_cell_name(cell)} {bound}: {_at(at)}neither reached the target; mean best "
                            f"evaluation {sym} {b_sym:.0f} vs none {b_none:.0f} steps")
            continue
        checks.append(_share(other, at) >= _share(base, at) and _median_steps(other, at) <= _median_steps(base, at))
        evidence.append(f"{_cell_name(cell)} {bound}: {_at(at)}{sym} {_reached(other, at)} reached, median "
                        f"{_k(_median_steps(other, at))}{_wall(other, at)} vs none {_reached(base, at)}, "
                        f"{_k(_median_steps(base, at))}{_wall(base, at)}")
    return _verdict(checks, evidence, claim, "no cell has both `none` and a symmetric variant under one bound")


def symmetry_cuts_bolt_samples(rows: list[dict]) -> dict:
    """For Bolt, symmetry reduces the sample complexity considerably: per Bolt cell and bound, each
    symmetric variant's median steps to the target ≤ CONSIDERABLY × ``none``'s (an unreached
    ``none`` against a reached symmetric median agrees)."""
    claim = "For Bolt, symmetry reduces the sample complexity considerably"
    checks, evidence = [], []
    for cell, bound, sym, other, base in _symmetry_pairs(rows):
        if cell[0] != "bolt":
            continue
        at = horizon(other, base)
        m_sym, m_none = _median_steps(other, at), _median_steps(base, at)
        if not np.isfinite(m_sym) and not np.isfinite(m_none):
            evidence.append(f"{_cell_name(cell)} {bound}: {_at(at)}neither {sym} nor none reached the target "
                            f"in half the seeds")
            continue
        checks.append(bool(m_sym <= CONSIDERABLY * m_none))
        ratio = m_sym / m_none if np.isfinite(m_none) and np.isfinite(m_sym) else None
        evidence.append(f"{_cell_name(cell)} {bound}: {_at(at)}{sym} median {_k(m_sym)}{_wall(other, at)} vs "
                        f"none {_k(m_none)}{_wall(base, at)}" + (f" (×{ratio:.2f})" if ratio is not None else ""))
    return _verdict(checks, evidence, claim, f"no Bolt cell where `none` or a symmetric variant reached the target "
                    f"in half its seeds ({'; '.join(evidence)})" if evidence
                    else "no Bolt cell with `none` and a symmetric variant")


def without_slip_similar_or_better(rows: list[dict]) -> dict:
    """Without SLIP, sample complexity, robustness and CoT are similar or better: per cell and
    symmetry, the constant bound's median steps ≤ SIMILAR × the SLIP bound's, its fresh-start episode
    length ≥ the SLIP's / SIMILAR, its mean CoT ≤ SIMILAR × the SLIP's."""
    claim = "Without SLIP, sample complexity, robustness and CoT are similar or better"
    checks, evidence = [], []
    for cell, sym, slip, const in _bound_pairs(rows):
        at = horizon(slip, const)
        ms, mc = _median_steps(slip, at), _median_steps(const, at)
        ls, lc = _mean(slip, "eval_length"), _mean(const, "eval_length")
        cs, cc = _mean(slip, "cost_of_transport"), _mean(const, "cost_of_transport")
        ok = mc <= SIMILAR * ms and lc >= ls / SIMILAR and (not np.isfinite(cs) or cc <= SIMILAR * cs)
        checks.append(bool(ok))
        evidence.append(f"{_cell_name(cell)} {sym}: {_at(at)}const/slip median steps {_k(mc)}/{_k(ms)}, fresh "
                        f"episode length {lc:.0f}/{ls:.0f}, CoT {cc:.2f}/{cs:.2f}")
    return _verdict(checks, evidence, claim, "no cell and symmetry with both bounds")


def without_slip_unnatural(rows: list[dict]) -> dict:
    """Without SLIP, gaits are unnatural (aperiodic, short rapid steps with nearly extended legs):
    per cell and symmetry, the constant bound's CoM height periodicity at its own stride period is
    lower, its stride period shorter and its mean CoM height (legs more extended) higher than the
    SLIP bound's."""
    claim = "Without SLIP, gaits are unnatural: aperiodic, short rapid steps with nearly extended legs"
    checks, evidence = [], []
    for cell, sym, slip, const in _bound_pairs(rows):
        vals = {k: (_mean(const, k), _mean(slip, k)) for k in ("periodicity_own_z", "stride_period", "com_height")}
        if any(not np.isfinite(v) for pair in vals.values() for v in pair):
            evidence.append(f"{_cell_name(cell)} {sym}: a rollout too short for the stride or periodicity")
            continue
        (pc, ps), (sc, ss), (hc, hs) = vals.values()
        checks.append(bool(pc < ps and sc < ss and hc > hs))
        evidence.append(f"{_cell_name(cell)} {sym}: const/slip periodicity {pc:.2f}/{ps:.2f}, stride "
                        f"{sc:.3f}/{ss:.3f} s, CoM height {hc:.3f}/{hs:.3f} m")
    return _verdict(checks, evidence, claim, "no cell and symmetry with both bounds and long enough rollouts"
                    + (f" ({'; '.join(evidence)})" if evidence else ""))


def slip_gaits_are_the_papers(rows: list[dict]) -> dict:
    """With SLIP, Solo trots and Bolt runs: every classified SLIP-bound seed's gait class is EXPECTED_GAIT's;
    seeds whose rollouts were too short for a class are counted in the evidence, not against the claim."""
    claim = "With SLIP, Solo trots and Bolt runs"
    checks, evidence = [], []
    for cell, variants in sorted(_cells(rows).items()):
        for (bound, sym), trials in sorted(variants.items()):
            if bound != "slip":
                continue
            classes = [t["gait"].get("gait") for t in trials]
            measured = [c for c in classes if c is not None]
            if not measured:
                continue
            want = EXPECTED_GAIT.get(cell[0])
            checks.append(all(c == want for c in measured))
            counts = ", ".join(f"{c} ×{measured.count(c)}" for c in sorted(set(measured)))
            evidence.append(f"{_cell_name(cell)} {sym}: {counts}"
                            + (f", {len(classes) - len(measured)} too short" if len(measured) < len(classes) else ""))
    return _verdict(checks, evidence, claim, "no SLIP-bound trial has a rollout long enough for a gait class")


def slip_spreads_less(rows: list[dict]) -> dict:
    """With SLIP, gait properties vary less across seeds: per cell and symmetry with ≥ 2 measured
    seeds under each bound, the std across seeds of each SPREAD_PROPERTIES property; agrees when the
    SLIP bound's std is the smaller in more than half of the compared properties."""
    claim = "With SLIP, gait properties (limb coordination, CoM trajectory) vary less across seeds"
    smaller, compared, evidence = 0, 0, []
    for cell, sym, slip, const in _bound_pairs(rows):
        parts = []
        for key in SPREAD_PROPERTIES:
            s = [t["gait"][key] for t in slip if t["gait"].get(key) is not None and np.isfinite(t["gait"][key])]
            c = [t["gait"][key] for t in const if t["gait"].get(key) is not None and np.isfinite(t["gait"][key])]
            if len(s) < 2 or len(c) < 2:
                continue
            compared += 1
            smaller += float(np.std(s)) < float(np.std(c))
            parts.append(f"{key} {np.std(s):.3g}/{np.std(c):.3g}")
        if parts:
            evidence.append(f"{_cell_name(cell)} {sym} (std slip/const): " + ", ".join(parts))
    if not compared:
        return {"claim": claim, "verdict": "not measurable",
                "evidence": "no cell and symmetry with 2 measured seeds under each bound"}
    verdict = "agrees" if smaller > compared / 2 else "disagrees"
    return {"claim": claim, "verdict": verdict,
            "evidence": f"SLIP's spread smaller in {smaller} of {compared} properties; " + "; ".join(evidence)}


def _robustness_rows(robustness: Path | dict) -> list[dict] | None:
    """The summary's rows (``robustness``: its path or the loaded summary); None where no file is there."""
    name = "the robustness summary" if isinstance(robustness, dict) else str(robustness)
    if isinstance(robustness, dict):
        summary = robustness
    elif not Path(robustness).is_file():
        return None
    else:
        try:
            summary = json.loads(Path(robustness).read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"{name} is not a robustness summary (a JSON object with rows): {exc}") from None
    if not isinstance(summary, dict) or not isinstance(summary.get("rows"), list):
        raise ValueError(f"{name} is not a robustness summary (a JSON object with rows)")
    for row in summary["rows"]:
        missing = [k for k in ROBUSTNESS_FIELDS if k not in row]
        if missing:
            raise ValueError(f"{name}: a row lacks {', '.join(missing)}")
    return summary["rows"]


def _robust_variants(rows: list[dict], robustness: Path | dict):
    """(cell, (bound, symmetry) → seed → (perturbation, magnitude) → row) for every cell of ``rows``
    (a cell without figures maps to {}); None where there is no summary."""
    figures = _robustness_rows(robustness)
    if figures is None:
        return None
    by_cell: dict = defaultdict(lambda: defaultdict(dict))
    for f in figures:
        key = (f["robot"], round(float(f["speed"]), 3))
        point = (f["perturbation"], float(f["magnitude"]))
        by_cell[key][(f["bound"], f["symmetry"])].setdefault(f["seed"], {})[point] = f
    return [(cell, by_cell.get((cell[0], round(float(cell[1]), 3)), {})) for cell in sorted(_cells(rows))]


_LASTING_NOTE = (f"a policy lasts when it survives ≥ {LASTS:.0%} of its unperturbed episodes at "
                 f"±{SPEED_TOLERANCE:.0%} of the target speed; a variant is compared with ≥ {MIN_LASTING} "
                 "lasting policies")


def lasts(nominal: dict) -> bool:
    """Whether a policy's unperturbed summary row makes it a lasting one (:data:`LASTS`)."""
    return (nominal["survived"] >= LASTS * nominal["episodes"] and nominal["speed_error"] is not None
            and abs(nominal["speed_error"]) <= SPEED_TOLERANCE * nominal["speed"])


def _lasting(policies: dict) -> dict:
    """The lasting ones of ``policies`` (seed → point → summary row)."""
    return {s: pts for s, pts in policies.items() if ("none", 0.0) in pts and lasts(pts[("none", 0.0)])}


def _kept_share(policies: dict, points: set) -> float:
    """Perturbed survivals among the unperturbed ones, pooled over ``policies`` and ``points``."""
    kept = sum(pts[p]["kept"] for pts in policies.values() for p in points)
    base = sum(pts[("none", 0.0)]["survived"] for pts in policies.values()) * len(points)
    return kept / base


def _points(*variants: dict) -> set:
    """The perturbed points every policy of every variant was measured at."""
    sets = [set(pts) - {("none", 0.0)} for v in variants for pts in v.values()]
    return set.intersection(*sets) if sets else set()


def _point_names(points: set) -> str:
    names = dict.fromkeys(n for n, _ in sorted(points))
    return "; ".join(f"{n} " + ", ".join(f"{m:+g}" for k, m in sorted(points) if k == n) for n in names)


def _compare_robustness(name: str, a: str, pa: dict, b: str, pb: dict) -> tuple[bool | None, str]:
    """(a's kept share − b's, or None where a comparison lacks lasting policies or points; evidence)."""
    la, lb = _lasting(pa), _lasting(pb)
    counts = f"{a} {len(la)}/{len(pa)} policies last, {b} {len(lb)}/{len(pb)}"
    points = _points(la, lb)
    if len(la) < MIN_LASTING or len(lb) < MIN_LASTING or not points:
        return None, f"{name}: {counts}: not measurable"
    ka, kb = _kept_share(la, points), _kept_share(lb, points)
    return ka - kb, (f"{name}: unperturbed survivals kept under {_point_names(points)}: {a} {ka:.0%} vs "
                     f"{b} {kb:.0%} ({counts})")


def symmetry_more_robust(rows: list[dict], robustness: Path | dict = ROBUSTNESS_SUMMARY) -> dict:
    """Exploiting symmetry results in more robust control policies: per cell of ``rows`` and bound, each
    symmetric variant keeps at least ROBUST_MARGIN more of its unperturbed survivals under the committed
    perturbations than ``none`` (lasting policies only, :data:`LASTS`, :data:`MIN_LASTING`)."""
    claim = "Exploiting symmetry results in more robust policies (survival under pushes)"
    variants = _robust_variants(rows, robustness)
    if variants is None:
        return {"claim": claim, "verdict": "not measurable", "evidence": f"no robustness summary at {robustness}"}
    checks, evidence = [], []
    for cell, figures in variants:
        for bound in ("slip", "const"):
            for sym in SYMMETRIC:
                if (bound, sym) in figures and (bound, "none") in figures:
                    diff, text = _compare_robustness(f"{_cell_name(cell)} {bound}", sym, figures[(bound, sym)],
                                                     "none", figures[(bound, "none")])
                    evidence.append(text)
                    if diff is not None:
                        checks.append(diff >= ROBUST_MARGIN)
    evidence += [_LASTING_NOTE] if evidence else []
    return _verdict(checks, evidence, claim, "; ".join(evidence) or "no cell of these trials has robustness figures "
                    "of a symmetric variant and `none` under one bound")


def without_slip_as_robust(rows: list[dict], robustness: Path | dict = ROBUSTNESS_SUMMARY) -> dict:
    """Without SLIP, gait robustness is similar or better: per cell of ``rows`` and symmetry, the constant
    bound keeps at most ROBUST_MARGIN less of its unperturbed survivals under the committed perturbations
    than the SLIP bound (lasting policies only)."""
    claim = "Without SLIP, robustness (survival under pushes) is similar or better"
    variants = _robust_variants(rows, robustness)
    if variants is None:
        return {"claim": claim, "verdict": "not measurable", "evidence": f"no robustness summary at {robustness}"}
    checks, evidence = [], []
    for cell, figures in variants:
        for sym in ("none", *SYMMETRIC):
            if ("slip", sym) in figures and ("const", sym) in figures:
                diff, text = _compare_robustness(f"{_cell_name(cell)} {sym}", "const", figures[("const", sym)],
                                                 "slip", figures[("slip", sym)])
                evidence.append(text)
                if diff is not None:
                    checks.append(diff >= -ROBUST_MARGIN)
    evidence += [_LASTING_NOTE] if evidence else []
    return _verdict(checks, evidence, claim, "; ".join(evidence) or "no cell of these trials has robustness figures "
                    "under both bounds")


CLAIMS = (symmetry_survives_better, symmetry_cuts_bolt_samples, without_slip_similar_or_better,
          without_slip_unnatural, slip_gaits_are_the_papers, slip_spreads_less, symmetry_more_robust,
          without_slip_as_robust)


def check_claims(rows: list[dict]) -> list[dict]:
    """Every claim of the paper, checked on the trial summaries ``rows`` (the robustness claims on the
    committed robustness figures of their cells, :data:`ROBUSTNESS_SUMMARY`)."""
    return [claim(rows) for claim in CLAIMS]
