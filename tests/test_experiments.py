"""A two-trial sweep through Ray Tune (locally, tiny budget), its resume, and the report."""
import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def load_grid():
    spec = importlib.util.spec_from_file_location("grid", ROOT / "experiments" / "grid.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_grid_is_the_papers():
    grid = load_grid()
    trials = grid.grid("bolt", (1.05, 2.10))
    assert len(trials) == 2 * 3 * 2 * 5
    assert {t["symmetry"] for t in trials} == {"none", "loss+augment", "equivariant"}
    assert {t["bound"] for t in trials} == {"slip", "const"}


def test_two_trial_sweep_through_ray_and_report(tmp_path):
    grid = load_grid()
    trials = [dict(robot="bolt", speed=1.05, bound=b, symmetry=s, seed=0)
              for b, s in (("slip", "equivariant"), ("const", "loss+augment"))]
    overrides = {"total_steps": 300, "warmup_steps": 150, "batch_size": 32, "max_episode_steps": 100,
                 "checkpoint_interval": 100, "log_interval": 100}
    summary = grid.run_grid(trials, tmp_path, overrides, cpus=2, eval_episodes=1)
    assert summary["failed"] == {} and len(summary["completed"]) == 2
    for t in trials:
        run = tmp_path / "trials" / grid.trial_name(**t)
        metrics = json.loads((run / "eval.json").read_text())
        assert metrics["episode_length"] > 0 and (run / "config.json").is_file() and (run / "policy.pt").is_file()
    # Re-running the same sweep finds every trial finished and does no training.
    before = {p: p.stat().st_mtime for p in (tmp_path / "trials").glob("*/policy.pt")}
    again = grid.run_grid(trials, tmp_path, overrides, cpus=2, eval_episodes=1)
    assert again["failed"] == {} and {p: p.stat().st_mtime for p in before} == before

    from symslip.analysis.report import make_report

    page = make_report(tmp_path, steps=100)
    text = page.read_text()
    assert "curves_bolt_1.05.png" in text and (page.parent / "curves_bolt_1.05.png").is_file()
    assert (page.parent / "cost_of_transport.png").is_file()
    assert "with-SLIP, equivariant" in text and "without-SLIP, loss+augment" in text
