"""The paper's claims checked on synthetic trial summaries: each verdict follows the figures."""
import numpy as np
import pytest

from symslip.analysis import claims as C
from symslip.analysis.gait import own_periodicity


def trial(robot="bolt", speed=1.05, bound="slip", symmetry="none", seed=0, steps_to=None, eval_length=500.0,
          cot=1.0, best=100.0, **gait):
    return {"robot": robot, "speed": speed, "bound": bound, "symmetry": symmetry, "seed": seed,
            "steps_to": steps_to, "wall_to": None if steps_to is None else steps_to / 200, "eval_length": eval_length,
            "best_eval_length": best, "cost_of_transport": cot, "forward_speed": speed, "gait": gait}


def seeds(steps: list, **kw):
    return [trial(seed=k, steps_to=s, **kw) for k, s in enumerate(steps)]


def test_symmetry_claims_follow_reach_and_median_steps():
    faster = seeds([100_000, 120_000, 150_000], symmetry="equivariant") + seeds([300_000, None, None])
    out = C.symmetry_survives_better(faster)
    assert out["verdict"] == "agrees" and "equivariant 3/3 reached, median 120k (10.0 min) vs none 1/3, never" \
        in out["evidence"]
    assert C.symmetry_cuts_bolt_samples(faster)["verdict"] == "agrees"
    slower = seeds([200_000, 210_000, None], symmetry="equivariant") + seeds([200_000, 220_000, 230_000])
    assert C.symmetry_survives_better(slower)["verdict"] == "disagrees"
    # 210k against 220k is faster, but not considerably (> 0.75 of none's median).
    close = seeds([200_000, 210_000, 215_000], symmetry="loss+augment") + seeds([200_000, 220_000, 230_000])
    assert C.symmetry_survives_better(close)["verdict"] == "agrees"
    assert C.symmetry_cuts_bolt_samples(close)["verdict"] == "disagrees"
    # Solo cells say nothing about Bolt's claim; a cell without `none` says nothing about either.
    solo = [{**t, "robot": "solo"} for t in faster]
    assert C.symmetry_cuts_bolt_samples(solo)["verdict"] == "not measurable"
    assert C.symmetry_survives_better(seeds([1, 2], symmetry="equivariant"))["verdict"] == "not measurable"
    # Where neither reaches the target, the longer best evaluation survives better.
    never = seeds([None, None], symmetry="equivariant", best=200.0) + seeds([None, None], best=300.0)
    out = C.symmetry_survives_better(never)
    assert out["verdict"] == "disagrees" and "equivariant 200 vs none 300" in out["evidence"]


def test_sample_complexity_compares_at_equal_env_steps():
    """Seeds that reached the target after the compared variant's seeds stopped unreached (a wall-clock
    budget that gave a slower variant fewer env steps) do not count as reached."""
    late = [dict(t, trained_steps=t["steps_to"]) for t in seeds([150_000, 160_000, 170_000], symmetry="equivariant")]
    short = [dict(t, trained_steps=100_000) for t in seeds([None, None, None], best=300.0)]
    assert C.horizon(late) == np.inf and C.horizon(late, short) == 100_000
    out = C.symmetry_survives_better(late + short)  # within 100k neither reached: the best evaluation decides
    assert out["verdict"] == "disagrees" and "within 100k env steps, neither reached the target" in out["evidence"]
    cut = C.symmetry_cuts_bolt_samples(late + short)  # no median within 100k on either side
    assert cut["verdict"] == "not measurable" and "within 100k env steps, neither equivariant nor none" in cut["evidence"]
    long = [dict(t, trained_steps=400_000) for t in seeds([None, None, None], best=300.0)]
    out = C.symmetry_survives_better(late + long)
    assert out["verdict"] == "agrees"
    assert "within 400k env steps, equivariant 3/3 reached, median 160k (13.3 min) vs none 0/3, never" in out["evidence"]


def test_budget_check_compares_the_horizon_with_the_slowest_equivariant_seed():
    from symslip.analysis.report import budget_lines

    eq = [dict(t, trained_steps=t["steps_to"]) for t in seeds([100_000, 150_000], symmetry="equivariant")]
    short = [dict(t, trained_steps=250_000) for t in seeds([None, 200_000], bound="const")]
    (b,) = C.budget_check(eq + short)
    assert b["horizon"] == 250_000 and b["slowest_equivariant"] == 150_000 and not b["enough"]
    assert "1.7× the slowest SLIP equivariant seed's 150k" in budget_lines([b])[0]
    long = [dict(t, trained_steps=300_000) for t in short]
    (b,) = C.budget_check(eq + long)
    assert b["ratio"] == 2.0 and b["enough"] and budget_lines([b])[0].endswith("long enough.")
    (b,) = C.budget_check(eq)  # every trial reached the target: no horizon to judge
    assert b["horizon"] == np.inf and b["enough"] is None
    (b,) = C.budget_check(long)
    assert b["slowest_equivariant"] is None and "no SLIP equivariant seed reached" in budget_lines([b])[0]
    assert [x["robot"] for x in C.budget_check(eq + [{**t, "robot": "solo"} for t in long])] == ["bolt", "solo"]


def test_claims_are_checked_again_on_a_committed_report(tmp_path):
    import json
    import shutil
    from pathlib import Path

    from symslip.analysis.report import CLAIMS_HEADING, remark_claims

    cell = Path(__file__).resolve().parents[1] / "experiments/results/solo_0.96"
    shutil.copytree(cell / "report", tmp_path / "report")
    page = remark_claims(tmp_path)
    claims = C.check_claims(json.loads((tmp_path / "report" / "trials.json").read_text()))
    assert json.loads((tmp_path / "report" / "claims.json").read_text()) == json.loads(json.dumps(claims))
    section = page.read_text().split(CLAIMS_HEADING)[1]
    assert page.read_text().count(CLAIMS_HEADING) == 1 and all(f"| {c['claim']} | **{c['verdict']}** |" in section
                                                               for c in claims)
    assert page.read_text() == (cell / "report" / "README.md").read_text()  # the committed page is up to date
    with pytest.raises(FileNotFoundError, match="trials.json not found"):
        remark_claims(tmp_path / "nothing")


def test_without_slip_claims_compare_the_bounds():
    slip = seeds([100_000, 100_000], eval_length=1000.0, cot=1.0, periodicity_own_z=0.9, stride_period=0.4,
                 com_height=0.30)
    similar = seeds([110_000, 120_000], bound="const", eval_length=950.0, cot=1.1, periodicity_own_z=0.3,
                    stride_period=0.2, com_height=0.34)
    assert C.without_slip_similar_or_better(slip + similar)["verdict"] == "agrees"
    assert C.without_slip_unnatural(slip + similar)["verdict"] == "agrees"
    costly = [{**t, "cost_of_transport": 2.0} for t in similar]
    assert C.without_slip_similar_or_better(slip + costly)["verdict"] == "disagrees"
    natural = [{**t, "gait": {**t["gait"], "periodicity_own_z": 0.95}} for t in similar]
    assert C.without_slip_unnatural(slip + natural)["verdict"] == "disagrees"
    assert C.without_slip_unnatural(slip)["verdict"] == "not measurable"


def test_gait_and_spread_claims():
    runs = [trial(gait="run", seed=k) for k in range(3)] + [trial(robot="solo", speed=0.96, gait="trot")]
    assert C.slip_gaits_are_the_papers(runs)["verdict"] == "agrees"
    hop = runs + [trial(gait="hop", seed=3, symmetry="equivariant")]
    out = C.slip_gaits_are_the_papers(hop)
    assert out["verdict"] == "disagrees" and "bolt 1.05 equivariant: hop ×1" in out["evidence"]
    assert C.slip_gaits_are_the_papers([trial()])["verdict"] == "not measurable"
    # A seed too short for a class is counted, not held against the seeds that were classified.
    short = runs + [trial(seed=4)]
    out = C.slip_gaits_are_the_papers(short)
    assert out["verdict"] == "agrees" and "bolt 1.05 none: run ×3, 1 too short" in out["evidence"]
    rng = np.random.default_rng(0)
    tight = [trial(seed=k, **{p: 1 + 0.01 * rng.normal() for p in C.SPREAD_PROPERTIES}) for k in range(4)]
    loose = [trial(seed=k, bound="const", **{p: 1 + 0.5 * rng.normal() for p in C.SPREAD_PROPERTIES})
             for k in range(4)]
    assert C.slip_spreads_less(tight + loose)["verdict"] == "agrees"
    flipped = [{**t, "bound": "const"} for t in tight] + [{**t, "bound": "slip"} for t in loose]
    assert C.slip_spreads_less(flipped)["verdict"] == "disagrees"
    assert [c["verdict"] in C.VERDICTS for c in C.check_claims(tight + loose)] == [True] * len(C.CLAIMS)


@pytest.mark.parametrize("period", [0.2, 0.39])
def test_own_periodicity_finds_the_period(period):
    t = np.arange(800) * 0.005
    value, lag = own_periodicity(np.sin(2 * np.pi * t / period) + 0.05 * np.cos(2 * np.pi * t / 0.07), 0.005)
    assert value > 0.95 and abs(lag - period) <= 0.005
    noise, _ = own_periodicity(np.random.default_rng(1).normal(size=800), 0.005)
    assert noise < 0.3
    assert own_periodicity(t, 0.005) is None  # a drift never turns negative: no oscillation


def robust(bound="slip", symmetry="none", nominal=(20, 20), kept=(10, 10), robot="bolt", speed=1.05,
           points=(("push_x", -0.3), ("push_y", 0.3)), error=-0.01):
    """Robustness-summary rows: per seed its unperturbed survivals and, at every point, the ones it keeps."""
    out = []
    for seed, (n, k) in enumerate(zip(nominal, kept)):
        base = {"robot": robot, "speed": speed, "bound": bound, "symmetry": symmetry, "seed": seed, "episodes": 20}
        out.append({**base, "perturbation": "none", "magnitude": 0.0, "survived": n, "kept": n,
                    "speed_error": error if n else None})
        out += [{**base, "perturbation": p, "magnitude": m, "survived": k + 1, "kept": k, "speed_error": error}
                for p, m in points]
    return {"rows": out}


def test_robustness_claims_compare_lasting_policies_only(tmp_path):
    cells = [trial(), trial(robot="solo", speed=0.96)]
    sym = robust(symmetry="equivariant", nominal=(20, 19), kept=(15, 14))["rows"]
    none = robust(nominal=(20, 20), kept=(5, 6))["rows"]
    out = C.symmetry_more_robust(cells, {"rows": sym + none})
    assert out["verdict"] == "agrees"
    assert "bolt 1.05 slip: unperturbed survivals kept under push_x -0.3; push_y +0.3: equivariant 74% vs none 28%" \
        in out["evidence"]
    weaker = robust(symmetry="equivariant", nominal=(20, 20), kept=(6, 6))["rows"]
    assert C.symmetry_more_robust(cells, {"rows": weaker + none})["verdict"] == "disagrees"
    # A variant whose policies fall unperturbed has no survivals to keep: the comparison is not made.
    falls = robust(nominal=(3, 0), kept=(0, 0))["rows"]
    out = C.symmetry_more_robust(cells, {"rows": sym + falls})
    assert out["verdict"] == "not measurable" and "equivariant 2/2 policies last, none 0/2" in out["evidence"]
    # Policies that stand still last but have no gait to keep.
    standing = robust(nominal=(20, 20), kept=(20, 20), error=-0.9)["rows"]
    out = C.symmetry_more_robust(cells, {"rows": sym + standing})
    assert out["verdict"] == "not measurable" and "equivariant 2/2 policies last, none 0/2" in out["evidence"]
    # One lasting policy of two is too few; the other policy's figures are not pooled in.
    one = robust(nominal=(20, 4), kept=(5, 0))["rows"]
    assert C.symmetry_more_robust(cells, {"rows": sym + one})["verdict"] == "not measurable"
    # Figures of another cell say nothing about these trials'.
    solo_only = [trial(robot="solo", speed=0.96)]
    assert C.symmetry_more_robust(solo_only, {"rows": sym + none})["verdict"] == "not measurable"
    assert C.symmetry_more_robust(cells, tmp_path / "missing.json")["verdict"] == "not measurable"
    (tmp_path / "bad.json").write_text("[1, 2]")
    with pytest.raises(ValueError, match="not a robustness summary"):
        C.symmetry_more_robust(cells, tmp_path / "bad.json")
    with pytest.raises(ValueError, match="a row lacks kept, speed_error"):
        C.symmetry_more_robust(cells, {"rows": [{k: v for k, v in none[0].items() if k not in ("kept", "speed_error")}]})
    # Without SLIP: the constant bound keeping about as much agrees, keeping far less disagrees.
    slip = robust(nominal=(20, 20), kept=(10, 10))["rows"]
    similar = robust(bound="const", nominal=(20, 18), kept=(10, 8))["rows"]
    assert C.without_slip_as_robust(cells, {"rows": slip + similar})["verdict"] == "agrees"
    fragile = robust(bound="const", nominal=(20, 18), kept=(2, 1))["rows"]
    assert C.without_slip_as_robust(cells, {"rows": slip + fragile})["verdict"] == "disagrees"


def test_robustness_claims_read_the_committed_figures():
    assert C.ROBUSTNESS_SUMMARY.is_file()
    cells = [trial(), trial(robot="solo", speed=0.96)]
    for claim in (C.symmetry_more_robust, C.without_slip_as_robust):
        out = claim(cells)
        assert out["verdict"] in C.VERDICTS and "bolt 1.05" in out["evidence"] and "solo 0.96" in out["evidence"]
