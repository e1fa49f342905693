"""The grid: two-trial sweeps through Ray Tune (a local instance on loopback, and a real two-node
cluster started with `ray start`), how trials end and resume, the light copy of the results, the report."""
import filecmp
import importlib.util
import json
import os
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest
import torch

import symslip

ROOT = Path(__file__).resolve().parents[1]
TINY = {"total_steps": 300, "warmup_steps": 150, "batch_size": 32, "max_episode_steps": 100,
        "checkpoint_interval": 100, "log_interval": 100}


def load_experiment(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "experiments" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def load_grid():
    return load_experiment("grid")


def test_commands_started_at_once_into_one_out_are_all_recorded(tmp_path):
    """Commands sharing an OUT may start together (the README's grid); each one's line and trials reach
    grid.json (before OUT's lock: a lost update, or one command's rename moving the other's file away)."""
    import multiprocessing

    grid, fork = load_grid(), multiprocessing.get_context("fork")
    commands = [fork.Process(target=grid.record_command, args=(tmp_path, f"command {k}", [{"seed": k}], {}))
                for k in range(32)]
    for c in commands:
        c.start()
    for c in commands:
        c.join()
    assert [c.exitcode for c in commands] == [0] * 32
    record = json.loads((tmp_path / "grid.json").read_text())
    assert sorted(c["command"] for c in record["commands"]) == sorted(f"command {k}" for k in range(32))
    assert sorted(t["seed"] for t in record["trials"]) == list(range(32))


def test_grid_is_the_papers():
    grid = load_grid()
    trials = grid.grid("bolt", (1.05, 2.10))
    assert len(trials) == 2 * 3 * 2 * 5
    assert {t["symmetry"] for t in trials} == {"none", "loss+augment", "equivariant"}
    assert {t["bound"] for t in trials} == {"slip", "const"}


def test_seeds_per_trial_groups_the_seeds_of_one_configuration():
    grid = load_grid()
    specs = [{"trial": t} for t in grid.grid("bolt", [1.05], seeds=range(5))]
    groups = grid.batched(specs, 2)
    assert grid.batched(specs, 1) == specs and len(groups) == 2 * 3 * 3  # 5 seeds -> 2 + 2 + 1 per config
    for group in groups:
        assert len({tuple(sorted((k, v) for k, v in g["trial"].items() if k != "seed")) for g in group}) == 1
    assert sorted(g["trial"]["seed"] for group in groups for g in group
                  if (g["trial"]["bound"], g["trial"]["symmetry"]) == ("slip", "none")) == [0, 1, 2, 3, 4]


@pytest.mark.xdist_group("ray")
def test_a_grid_trial_trains_several_seeds_in_one_process(tmp_path):
    grid = load_grid()
    trials = [dict(robot="bolt", speed=1.05, bound="slip", symmetry="equivariant", seed=s) for s in (0, 1)]
    trials.append(dict(robot="bolt", speed=1.05, bound="const", symmetry="none", seed=0))
    overrides = {**TINY, "eval_interval": 100, "stop_eval_length": 0}
    summary = grid.run_grid(trials, tmp_path, overrides, cpus=2, eval_episodes=1, seeds_per_trial=2)
    names = sorted(grid.trial_name(**t) for t in trials)
    assert summary["failed"] == {} and summary["completed"] == names and set(summary["ended"].values()) == {"steps"}
    for name in names:
        record = json.loads((tmp_path / "trials" / name / "trial.json").read_text())
        assert record["seeds_in_process" if "slip" in name else "ended"] == (2 if "slip" in name else "steps")
        assert json.loads((tmp_path / "trials" / name / "eval.json").read_text())["episode_length"] > 0
    pids = {json.loads((tmp_path / "trials" / n / "trial.json").read_text())["pid"] for n in names if "slip" in n}
    assert len(pids) == 1  # the two SLIP seeds trained in one process


@pytest.mark.xdist_group("ray")  # one Ray test at a time: each starts its own cluster
def test_two_trial_sweep_through_ray_collect_and_report(tmp_path, monkeypatch):
    grid, collect = load_grid(), load_experiment("collect_results")
    from symslip.sac.checkpoint import load_checkpoint

    trials = [dict(robot="bolt", speed=1.05, bound=b, symmetry=s, seed=0)
              for b, s in (("slip", "equivariant"), ("const", "loss+augment"))]
    names = sorted(grid.trial_name(**t) for t in trials)
    overrides = {**TINY, "eval_interval": 100, "stop_eval_length": 0}
    summary = grid.run_grid(trials, tmp_path, overrides, cpus=2, eval_episodes=1, command="bolt.py --first")
    assert summary["failed"] == {} and summary["completed"] == names
    assert summary["ended"] == {name: "steps" for name in names}
    for name in names:
        run = tmp_path / "trials" / name
        metrics = json.loads((run / "eval.json").read_text())
        assert metrics["episode_length"] > 0 and (run / "config.json").is_file() and (run / "policy.pt").is_file()
        record = json.loads((run / "trial.json").read_text())
        assert record["ended"] == "steps" and record["step"] >= 300 and record["resumed_from_step"] is None
        assert record["node_id"] and record["elapsed_s"] > 0 and record["last_eval_length"] > 0
    # Re-running the same sweep finds every trial finished: it reads them, training nothing, starting no Ray.
    before = {p: p.stat().st_mtime for p in (tmp_path / "trials").glob("*/policy.pt")}

    def no_cluster(*args, **kwargs):
        raise AssertionError("a grid whose trials are all finished started Ray")

    with monkeypatch.context() as patched:
        patched.setattr(grid, "ray_session", no_cluster)
        again = grid.run_grid(trials, tmp_path, overrides, cpus=2, eval_episodes=1, command="bolt.py --second")
    assert again["failed"] == {} and again["completed"] == names and again["ended"] == summary["ended"]
    assert {p: p.stat().st_mtime for p in before} == before
    commands = json.loads((tmp_path / "grid.json").read_text())["commands"]
    assert [c["command"] for c in commands] == ["bolt.py --first", "bolt.py --second"]

    light = tmp_path / "light"
    done = collect.collect(tmp_path, light)
    assert done["trials"] == names and done["unfinished"] == []
    for name in names:
        src, dst = tmp_path / "trials" / name, light / "trials" / name
        kept = {p.name for p in dst.iterdir()}
        assert {"config.json", "metrics.csv", "eval.csv", "eval.json", "trial.json", "policy.pt", "provenance.json"} <= kept
        assert kept <= set(collect.TRIAL_FILES) | {collect.BEST}  # no checkpoints/, no tb/
        assert filecmp.cmp(src / "policy.pt", dst / "policy.pt", shallow=False)
        best, final = load_checkpoint(src / collect.BEST), load_checkpoint(src / "policy.pt")
        if (dst / collect.BEST).is_file():
            assert not collect.same_weights(best, final)
            half = load_checkpoint(dst / collect.BEST)
            assert all(v.dtype == torch.float16 for v in half["plain_actor"].values())
            assert half["eval"] == best["eval"]
        else:
            assert collect.same_weights(best, final)
    full = sum(p.stat().st_size for p in (tmp_path / "trials").rglob("*") if p.is_file())
    checkpoints = sum(p.stat().st_size for p in (tmp_path / "trials").glob("*/checkpoints/*") if p.is_file())
    assert checkpoints > 0 and done["bytes"] <= full - checkpoints
    assert done["bytes"] == sum(p.stat().st_size for p in light.rglob("*") if p.is_file())
    assert (light / "grid.json").is_file() and (light / "summary.json").is_file()
    with pytest.raises(FileExistsError, match="not empty"):
        collect.collect(tmp_path, light)
    grid_record = json.loads((tmp_path / "grid.json").read_text())
    assert grid_record["trials"] == trials  # the second command's trials were listed already: not twice

    # --add: a copy made when one trial had finished takes the other one later; the same one is skipped.
    early, cell = tmp_path / "early", tmp_path / "cell"
    shutil.copytree(tmp_path / "trials" / names[0], early / "trials" / names[0])
    first = {**grid_record, "commands": grid_record["commands"][:1], "trials": [t for t in trials
                                                                                if grid.trial_name(**t) == names[0]]}
    (early / "grid.json").write_text(json.dumps(first))
    (early / "summary.json").write_text(json.dumps({"completed": [names[0]], "failed": {},
                                                    "ended": {names[0]: "steps"}, "wall_time_s": 1.0}))
    collect.collect(early, cell)
    added = collect.add(tmp_path, cell)
    assert added["trials"] == [names[1]] and added["skipped"] == [names[0]]
    assert filecmp.cmp(tmp_path / "trials" / names[1] / "policy.pt", cell / "trials" / names[1] / "policy.pt",
                       shallow=False)
    merged, merged_summary = (json.loads((cell / n).read_text()) for n in ("grid.json", "summary.json"))
    assert [c["command"] for c in merged["commands"]] == ["bolt.py --first", "bolt.py --second"]
    assert sorted(merged["trials"], key=str) == sorted(trials, key=str)
    assert merged_summary["completed"] == names and merged_summary["ended"] == {n: "steps" for n in names}
    assert collect.add(tmp_path, cell)["trials"] == []  # adding again adds nothing
    (cell / "trials" / names[0] / "eval.json").write_text("{}")
    with pytest.raises(FileExistsError, match=f"different copy of {names[0]}"):
        collect.add(tmp_path, cell)
    (early / "grid.json").write_text(json.dumps({**first, "overrides": {**overrides, "total_steps": 600,
                                                                         "time_limit_s": 99.0}}))
    with pytest.raises(ValueError, match="overrides differ .* in total_steps: not"):  # the budget may differ
        collect.add(early, light)
    (early / "grid.json").write_text(json.dumps({**first, "overrides": {**overrides, "time_limit_s": 99.0}}))
    assert collect.add(early, light)["skipped"] == [names[0]]  # another budget: the same cell
    with pytest.raises(FileNotFoundError, match="earlier copy"):
        collect.add(tmp_path, tmp_path / "nowhere")

    from symslip.analysis.report import make_report

    page = make_report(light, steps=100)  # the light copy is enough for the report
    text = page.read_text()
    assert "curves_bolt_1.05.png" in text and (page.parent / "curves_bolt_1.05.png").is_file()
    assert (page.parent / "cost_of_transport.png").is_file()
    assert "with-SLIP, equivariant" in text and "without-SLIP, loss+augment" in text
    assert "## The paper's claims, checked" in text and "| 0/1 |" in text  # 300 steps reach no 1000-step evaluation
    rows = json.loads((page.parent / "trials.json").read_text())
    assert {(r["bound"], r["symmetry"]) for r in rows} == {("slip", "equivariant"), ("const", "loss+augment")}

    # A run committed elsewhere joins a cell's report through --include; the same trial twice is an error.
    part = tmp_path / "part"
    shutil.copytree(light / "trials" / names[0], part / "trials" / names[0])
    elsewhere = light / "trials" / names[1]
    page = make_report(part, steps=100, include=(elsewhere,))
    rows = json.loads((page.parent / "trials.json").read_text())
    assert {(r["bound"], r["symmetry"]) for r in rows} == {("slip", "equivariant"), ("const", "loss+augment")}
    assert "## Included runs" in page.read_text() and f"light/trials/{names[1]}" in page.read_text()
    with pytest.raises(ValueError, match="two runs of the trial"):
        make_report(part, steps=100, include=(light / "trials",))
    with pytest.raises(FileNotFoundError, match="neither a run folder"):
        make_report(part, steps=100, include=(tmp_path / "nowhere",))


def tiny_spec(out: Path, seed: int = 0, **overrides) -> dict:
    return {"trial": dict(robot="bolt", speed=1.05, bound="slip", symmetry="none", seed=seed),
            "overrides": {**TINY, **overrides}, "out": str(out), "eval_episodes": 1}


def test_a_trial_that_fails_before_it_starts_is_named_among_the_failed():
    """Tune gives a trial that failed before it started (its trainable not importable in the worker)
    no config: its group is paired by elimination and reported failed with that error."""
    from types import SimpleNamespace

    grid = load_grid()
    groups = [{"trial": dict(robot="bolt", speed=1.05, bound="slip", symmetry=s, seed=0)} for s in ("none", "equivariant")]
    results = [SimpleNamespace(config={"spec": groups[0]}, error=None),
               SimpleNamespace(config=None, error=RuntimeError("worker: No module named 'symslip'"))]
    paired = grid.paired_outcomes(groups, results)
    assert paired == [(groups[0], None), (groups[1], results[1].error)]
    assert str(grid.paired_outcomes(groups[1:], [])[0][1]) == "its Ray trial reported no result"


def test_trials_record_how_they_ended_and_a_trained_one_is_only_evaluated(tmp_path):
    grid = load_grid()
    cases = {"steps": {}, "reached": {"eval_interval": 100, "stop_eval_length": 1}, "budget": {"time_limit_s": 1e-3}}
    records = {}
    for seed, (why, extra) in enumerate(cases.items()):
        spec = tiny_spec(tmp_path, seed, **extra)
        metrics = grid.run_trial(spec)
        run = tmp_path / "trials" / grid.trial_name(**spec["trial"])
        assert json.loads((run / "eval.json").read_text()) == metrics
        records[why] = json.loads((run / "trial.json").read_text())
        assert records[why]["ended"] == why
    assert records["steps"]["step"] >= 300
    assert records["reached"]["step"] < 200 and records["reached"]["last_eval_length"] >= 1  # the first evaluation
    assert records["budget"]["step"] < 100 and records["budget"]["elapsed_s"] >= 1e-3
    # A trial killed after training, before its evaluation, is only evaluated when run again; the
    # error an earlier run of the trial left is dropped once the trial has finished.
    spec = tiny_spec(tmp_path, 0)
    run = tmp_path / "trials" / grid.trial_name(**spec["trial"])
    (run / "eval.json").unlink()
    (run / "error.txt").write_text("Traceback ...\nKilledWorker: an earlier run\n")
    trained = (run / "policy.pt").stat().st_mtime_ns, (run / "trial.json").read_text()
    assert grid.run_trial(spec)["episode_length"] > 0 and (run / "eval.json").is_file()
    assert ((run / "policy.pt").stat().st_mtime_ns, (run / "trial.json").read_text()) == trained
    assert not (run / "error.txt").exists()


def test_an_interrupted_trial_resumes_with_the_time_it_had_spent(tmp_path):
    grid = load_grid()
    from symslip.sac import train
    from symslip.sac.checkpoint import latest_checkpoint, load_checkpoint

    budget = 100.0
    spec = tiny_spec(tmp_path, time_limit_s=budget)
    run = tmp_path / "trials" / grid.trial_name(**spec["trial"])

    class Killed(Exception):
        pass

    def kill(step: int) -> None:
        if step >= 150:
            raise Killed

    with pytest.raises(Killed):
        train(grid.trial_config(spec), run, progress=False, callback=kill)
    path = latest_checkpoint(run)
    state = load_checkpoint(path)
    assert state["step"] >= 100 and not (run / "policy.pt").exists()
    state["elapsed"] = budget - 1e-3  # as if its first run had spent all but a millisecond of the budget
    torch.save(state, path)
    grid.run_trial(spec)
    record = json.loads((run / "trial.json").read_text())
    assert record["resumed_from_step"] == state["step"] and record["ended"] == "budget"
    assert record["elapsed_s"] >= budget and record["step"] < 300  # the budget went on, it did not restart


def test_grid_cli_rejects_bad_values_in_one_line(tmp_path, capsys):
    grid = load_grid()
    bad = {("--budget-s", "-5"): "argument --budget-s: must be > 0, got -5",
           ("--budget-s", "nan"): "argument --budget-s: must be > 0, got nan",
           ("--steps", "1e6"): "argument --steps: expected an integer, got '1e6'",
           ("--eval-interval", "0"): "--stop-eval-length 1000 needs evaluations",
           ("--symmetries", "mirror"): "unknown symmetry mode 'mirror'",
           ("--first-seed", "-1"): "argument --first-seed: must be >= 0, got -1",
           ("--set", "lr=fast"): "--set lr=fast: could not parse it: field lr expects float",
           ("--set", "learning_rate=0.001"): "unknown SACConfig fields ['learning_rate']"}
    for args, message in bad.items():
        with pytest.raises(SystemExit) as exit_:
            grid.main("bolt", (1.05,), [*args, "--out", str(tmp_path / "grid")])
        err = capsys.readouterr().err
        assert exit_.value.code == 2 and message in err and err.count("\n") == 1, err
    assert not (tmp_path / "grid").exists()  # nothing was started


def test_grid_summary_keeps_the_parts_other_commands_ran(tmp_path):
    """Parts of one grid (other seeds, say) run by several commands into one OUT: summary.json lists
    them all, each trial with its latest outcome."""
    grid = load_grid()
    path = tmp_path / "summary.json"
    first = {"completed": ["a", "b"], "failed": {"c": "boom"}, "ended": {"a": "steps", "b": "budget"}, "wall_time_s": 5.0}
    path.write_text(json.dumps(grid._merged(path, first)))
    assert json.loads(path.read_text()) == first
    second = {"completed": ["c"], "failed": {"b": "killed"}, "ended": {"c": "reached"}, "wall_time_s": 3.0}
    assert grid._merged(path, second) == {"completed": ["a", "c"], "failed": {"b": "killed"},
                                           "ended": {"a": "steps", "c": "reached"}, "wall_time_s": 3.0}


def _stat(stat: Path) -> list[str] | None:
    """The fields of a /proc/PID/stat after the command name (state, ppid, pgrp, ...); None once gone."""
    try:
        return stat.read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None


def _descendants(pid: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        if (fields := _stat(stat)) is None:
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    found, todo = set(), [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            found.add(child)
            todo.append(child)
    return found


@pytest.mark.skipif(shutil.which("ss") is None, reason="needs `ss` (iproute2) to list listening sockets")
@pytest.mark.xdist_group("ray")  # one Ray test at a time: each starts its own cluster
def test_local_ray_listens_on_loopback_only():
    grid = load_grid()
    with grid.ray_session(cpus=1):
        import ray

        ray.get(ray.remote(lambda: 0).remote())  # a worker is up too
        ours = _descendants(os.getpid()) | {os.getpid()}
        lines = subprocess.run(["ss", "-ltnpH"], capture_output=True, text=True, check=True).stdout.splitlines()
        listening = [line.split()[3] for line in lines
                     if any(int(pid) in ours for pid in re.findall(r"pid=(\d+)", line))]
    assert len(listening) >= 4, lines  # GCS, raylet, this driver, the worker, ...
    assert all(re.fullmatch(r"(127\.0\.0\.1|\[::ffff:127\.0\.0\.1\]|\[::1\]):\d+", a) for a in listening), listening
    assert grid.LOOPBACK_ENV not in os.environ  # restored


RAY = shutil.which("ray", path=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _alive(groups: list[int]) -> list[int]:
    """Pids of the processes (zombies aside) in these process groups."""
    pids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        if (fields := _stat(stat)) is None:
            continue
        if int(fields[2]) in groups and fields[0] != "Z":
            pids.append(int(stat.parent.name))
    return pids


def _stop_groups(groups: list[int]) -> list[int]:
    """SIGKILL the process groups (what `ray stop --force` sends, here to these groups only: Ray's
    servers take over 10 s to heed a SIGTERM); returns the pids still alive 5 s later."""
    for group in groups:
        try:
            os.killpg(group, signal.SIGKILL)
        except ProcessLookupError:
            pass
    deadline = time.monotonic() + 5.0
    while _alive(groups) and time.monotonic() < deadline:
        time.sleep(0.1)
    return _alive(groups)


@pytest.fixture
def two_node_cluster():
    """A Ray head and a second node on this machine, joined through the loopback address, with a
    token of their own; yields (address, env for a driver). Each `ray start` runs in a new process
    group (its daemons and workers stay in it), so teardown stops exactly these processes."""
    port = _free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")}
    env.update(RAY_AUTH_MODE="token", RAY_AUTH_TOKEN=secrets.token_hex(32), PYTHONPATH=str(ROOT))
    temp = [tempfile.mkdtemp(prefix="ray", dir="/tmp") for _ in range(2)]  # short: socket paths must fit 107 bytes
    common = ["--num-cpus=1", "--object-store-memory=100000000", "--disable-usage-stats"]
    head = [RAY, "start", "--head", "--node-ip-address=127.0.0.1", f"--port={port}", "--include-dashboard=false",
            "--dashboard-host=127.0.0.1", f"--ray-client-server-port={_free_port()}", f"--temp-dir={temp[0]}", *common]
    node = [RAY, "start", f"--address=127.0.0.1:{port}", f"--temp-dir={temp[1]}", *common]
    groups: list[int] = []
    try:
        for cmd in (head, node):
            proc = subprocess.Popen(cmd, env=env, start_new_session=True, stdout=subprocess.PIPE,
                                    stderr=subprocess.STDOUT, text=True)
            groups.append(proc.pid)
            out, _ = proc.communicate(timeout=60)
            assert proc.returncode == 0, out
        yield f"127.0.0.1:{port}", env, groups
    finally:
        left = _stop_groups(groups)
        for d in temp:
            shutil.rmtree(d, ignore_errors=True)
        assert not left, f"Ray processes survived the teardown: {left}"


@pytest.mark.skipif(RAY is None, reason="needs the `ray` command-line tool (ray start) beside this Python")
@pytest.mark.xdist_group("ray")  # one Ray test at a time: each starts its own cluster
def test_grid_runs_on_a_two_node_ray_cluster(tmp_path, two_node_cluster):
    address, env, groups = two_node_cluster
    grid = load_grid()
    driver = subprocess.Popen(
        [sys.executable, str(ROOT / "experiments" / "bolt.py"), "--address", address, "--out", str(tmp_path),
         "--speeds", "1.05", "--bounds", "slip", "--symmetries", "none", "--seeds", "2", "--steps", "200",
         "--warmup-steps", "100", "--eval-interval", "100", "--stop-eval-length", "0", "--eval-episodes", "1"],
        env=env, cwd=ROOT, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    groups.append(driver.pid)
    out, _ = driver.communicate(timeout=120)
    assert driver.returncode == 0, out[-3000:]
    assert "completed 2/2 trials" in out and "ended: steps 2" in out
    records = [json.loads((tmp_path / "trials" / grid.trial_name("bolt", 1.05, "slip", "none", seed) /
                           "trial.json").read_text()) for seed in (0, 1)]
    assert all(r["ended"] == "steps" and r["step"] >= 200 for r in records)
    assert len({r["node_id"] for r in records}) == 2  # one trial on each 1-CPU node
    command = json.loads((tmp_path / "grid.json").read_text())["commands"][0]["command"]
    assert f"--address {address}" in command and command.endswith("--eval-episodes 1")


def _running(pid: int) -> bool:
    return (fields := _stat(Path(f"/proc/{pid}/stat"))) is not None and fields[0] != "Z"


def _checkpointed_step(run: Path) -> int:
    """The step of the run's latest checkpoint, from its file name (-1: none yet)."""
    from symslip.sac.checkpoint import latest_checkpoint

    path = latest_checkpoint(run) if run.is_dir() else None
    return int(re.fullmatch(r"step_(\d+)\.pt", path.name).group(1)) if path else -1


@pytest.mark.xdist_group("ray")  # one Ray test at a time: each starts its own cluster
def test_a_grid_whose_driver_is_killed_resumes_with_the_same_command(tmp_path):
    """Kill the driver (its process group: the driver and the local Ray instance it started, as a
    closed terminal would) once both trials have a checkpoint; the same command line then finishes
    the grid, each trial resuming from the last checkpoint it had written, not from the start."""
    grid = load_grid()
    from symslip.sac.checkpoint import latest_checkpoint, load_checkpoint

    steps = 1500
    command = [sys.executable, str(ROOT / "experiments" / "bolt.py"), "--out", str(tmp_path), "--cpus", "2",
               "--speeds", "1.05", "--bounds", "slip", "--symmetries", "none", "--seeds", "2", "--steps", str(steps),
               "--eval-interval", "0", "--stop-eval-length", "0", "--eval-episodes", "1",
               *[a for k, v in {**TINY, "checkpoint_interval": 200, "buffer_size": 10_000}.items() if k != "total_steps"
                 for a in ("--set", f"{k}={v}")]]
    runs = [tmp_path / "trials" / grid.trial_name("bolt", 1.05, "slip", "none", seed) for seed in (0, 1)]
    driver = subprocess.Popen(command, cwd=ROOT, start_new_session=True, stdout=subprocess.DEVNULL,
                              stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 120
        while not all(_checkpointed_step(r) > 0 for r in runs):  # past the step-0 checkpoint
            assert driver.poll() is None and time.monotonic() < deadline, "no checkpoints before the driver ended"
            time.sleep(0.2)
        ours = _descendants(driver.pid)  # Ray's servers, and its trial workers in process groups of their own
        at_kill = {r: _checkpointed_step(r) for r in runs}
    finally:
        left = _stop_groups([driver.pid])
    assert not left, f"processes of the killed grid survived: {left}"
    deadline = time.monotonic() + 15  # a trial worker exits once it finds its raylet gone
    while (orphans := [p for p in ours if _running(p)]) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not orphans, f"trial workers of the killed grid still run: {orphans}"
    assert not any((r / "trial.json").exists() for r in runs)  # killed mid-training
    saved = {r: load_checkpoint(latest_checkpoint(r))["step"] for r in runs}
    assert saved == {r: _checkpointed_step(r) for r in runs}
    assert all(at_kill[r] <= saved[r] < steps for r in runs), (at_kill, saved)  # the workers' last steps count
    again = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert again.returncode == 0 and "completed 2/2 trials" in again.stdout, again.stdout[-3000:] + again.stderr[-3000:]
    for run in runs:
        record = json.loads((run / "trial.json").read_text())
        assert record["resumed_from_step"] == saved[run] and record["ended"] == "steps" and record["step"] >= steps
        assert (run / "eval.json").is_file()
    commands = json.loads((tmp_path / "grid.json").read_text())["commands"]
    assert len(commands) == 2 and commands[0]["command"] == commands[1]["command"]


def load_time_to_run():
    spec = importlib.util.spec_from_file_location("time_to_run", ROOT / "experiments" / "time_to_run.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


FAKE_TRAIN = """import os, signal, sys, time
from pathlib import Path
log = Path(os.environ["FAKE_TRAIN_LOG"])
def stop(signum, frame):
    with log.open("a") as f:
        f.write(f"stopped {os.getpid()}\\n")
    sys.exit(0)
signal.signal(signal.SIGTERM, stop)
with log.open("a") as f:
    f.write(f"started {os.getpid()}\\n")
time.sleep(120)
"""


def test_time_to_run_stopped_with_sigterm_stops_its_runs(tmp_path):
    """Killing the instrument stops the training run it started (SIGTERM) and starts no other: no
    orphan trains on."""
    fake, log = tmp_path / "symslip", tmp_path / "fake.log"
    fake.write_text(f"#!{sys.executable}\n" + FAKE_TRAIN)
    fake.chmod(0o755)
    driver = (f"import importlib.util, sys\nspec = importlib.util.spec_from_file_location('ttr', {str(ROOT / 'experiments' / 'time_to_run.py')!r})\n"
              "ttr = importlib.util.module_from_spec(spec); spec.loader.exec_module(ttr)\n"
              f"ttr.SYMSLIP = {str(fake)!r}\n"
              f"sys.exit(ttr.main(['--seeds', '2', '--jobs', '1', '--variant', 'd=default', '--out', {str(tmp_path / 'out')!r}]))\n")
    proc = subprocess.Popen([sys.executable, "-c", driver], env={**os.environ, "FAKE_TRAIN_LOG": str(log)},
                            stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while not (log.is_file() and "started" in log.read_text()):
        assert proc.poll() is None and time.time() < deadline, "the fake training run never started"
        time.sleep(0.1)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130 and "interrupted; the same command resumes" in err
    lines = log.read_text().split()
    pid = int(lines[1])
    assert lines == ["started", str(pid), "stopped", str(pid)]  # the second seed never started
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)


def test_time_to_run_reads_first_crossings_and_variants(tmp_path):
    ttr = load_time_to_run()
    assert ttr.parse_variant("eq=default,symmetry=equivariant,n_envs=4") == \
        ("eq", "default", {"symmetry": "equivariant", "n_envs": 4})
    assert ttr.parse_variant("w128=default,hidden=[128,128],lr=0.001") == \
        ("w128", "default", {"hidden": [128, 128], "lr": 0.001})
    run = tmp_path / "run"
    run.mkdir()
    (run / "eval.csv").write_text("step,wall_s,length,min_length,max_length,return\n"
                                  "5000,10,40,30,50,1\n10000,20,120,90,150,2\n15000,30,90,80,100,2\n"
                                  "20000,40,260,200,300,3\n")
    rows = ttr.eval_rows(run)
    assert ttr.first_reach(rows, 100) == {"step": 10000, "wall_s": 20.0}
    assert ttr.first_reach(rows, 250) == {"step": 20000, "wall_s": 40.0}  # the dip at 15k does not reset it
    assert ttr.first_reach(rows, 500) is None


def test_time_to_run_trains_a_run_on_from_its_first_1000_step_evaluation(tmp_path, monkeypatch):
    """--train-on N: a run that first reached 1 000 at env step R resumes with no early stop up to
    R + N; nothing for a run that never reached 1 000 or that is there already."""
    ttr = load_time_to_run()
    launched = []
    monkeypatch.setattr(ttr, "_launch", lambda cmd, log: launched.append(cmd))
    run = tmp_path / "run"
    run.mkdir()
    header = "step,wall_s,length,min_length,max_length,return\n"
    (run / "eval.csv").write_text(header + "5000,10,400,300,500,1\n10000,20,1000,1000,1000,2\n")
    ttr.train_further(run, 50_000)
    assert launched == [[ttr.SYMSLIP, "train", "--no-progress", "--resume", str(run), "--set", "stop_eval_length=0",
                         "--set", "total_steps=60000"]]
    (run / "eval.csv").write_text(header + "5000,10,400,300,500,1\n10000,20,1000,1000,1000,2\n60000,90,980,950,1000,2\n")
    ttr.train_further(run, 50_000)
    (run / "eval.csv").write_text(header + "5000,10,400,300,500,1\n10000,20,900,800,1000,2\n")
    ttr.train_further(run, 50_000)
    assert len(launched) == 1


def test_time_to_run_ablates_each_lever_of_the_preset_and_tables_the_variants():
    from symslip.sac import SACConfig, preset_config
    from symslip.sac.presets import LEVERS, PRESETS

    ttr = load_time_to_run()
    paper = SACConfig()
    for robot in ("bolt", "solo"):
        variants = ttr.ablation_variants("default", robot, "slip")
        assert variants[0] == ("default", "default", {})
        full = preset_config("default", robot=robot)
        for label, preset, off in variants[1:]:
            lever = LEVERS[label[len("no-"):]]
            assert preset == "default" and set(off) <= set(lever[1])
            less = preset_config(preset, robot=robot, **off)
            changed = {f for f in SACConfig.__dataclass_fields__ if getattr(less, f) != getattr(full, f)}
            assert changed == set(off) and all(getattr(less, f) == getattr(paper, f) for f in off), label
        # every field the preset sets away from the paper's is some lever's, or no lever (the symmetry, the bookkeeping)
        levers = {f for _, fields in LEVERS.values() for f in fields}
        away = {f for f in SACConfig.__dataclass_fields__ if getattr(full, f) != getattr(paper, f)}
        bookkeeping = {"symmetry", "threads", "eval_interval", "preset"} | ({"robot"} if robot != paper.robot else set())
        assert away - levers == bookkeeping
    labels = [v[0] for v in ttr.ablation_variants("default", "bolt", "slip")]
    assert {"no-clock", "no-feasible-reference", "no-swing-reward", "no-simultaneous"} <= set(labels)
    assert "no-swing-reward" not in [v[0] for v in ttr.ablation_variants("default", "solo", "slip")]  # not Solo's
    assert "no-randomisation" in [v[0] for v in ttr.ablation_variants("robust", "bolt", "slip")]
    assert PRESETS["default"]["update"] == "simultaneous"

    def seed(step, lengths, gait):
        return {"reach": {"1000": {"step": step, "wall_s": 1.0} if step else None},
                "final": {"episode_lengths": lengths}, "gait": {"gait": gait} if gait else {}}
    summary = {"variants": {"default": {"0": seed(120_000, [1000] * 5, "run"), "1": seed(100_000, [1000, 400], "run")},
                            "no-clock": {"0": seed(None, [90, 80], None), "1": seed(300_000, [1000], "irregular")}}}
    rows = ttr.variants_table(summary).splitlines()
    assert rows[2] == "| default | — | 2 / 2 | 110k (100k–120k) | 6 / 7 | run ×2 |"
    assert rows[3] == "| no-clock | without the gait clock | 1 / 2 | 300k (300k–300k) | 1 / 3 | irregular ×1, — ×1 |"


def test_time_to_run_spread_is_mean_and_std_across_seeds():
    ttr = load_time_to_run()
    gait = lambda z, corr, name: {"episode_length": 1000.0, "periodicity_z": z,  # noqa: E731
                                  "contact_corr_diagonal": corr, "gait": name}
    summary = {"variants": {"slip": {"0": {"gait": gait(0.8, 0.9, "trot")}, "1": {"gait": gait(0.6, 0.7, "trot")}},
                            "const": {"0": {"gait": {"episode_length": 40.0}}}}}
    rows = ttr.spread(summary).splitlines()
    slip = next(r for r in rows if r.startswith("| slip |"))
    assert "| 2 | 1e+03 ± 0 |" in slip and "0.7 ± 0.1 |" in slip and "diagonal +0.80 ± 0.10" in slip
    assert slip.endswith("| trot |")
    const = next(r for r in rows if r.startswith("| const |"))
    assert "| 1 | 40 ± 0 | — |" in const and const.endswith("| — |")


def test_time_to_run_table_says_how_final_episodes_ended():
    ttr = load_time_to_run()
    final = {"episode_length": 108.0, "forward_speed": 1.06, "cost_of_transport": 1.16,
             "end_reasons": {"zdot in stance": 3, "time limit": 2}}
    run = {"reach": {str(t): None for t in ttr.THRESHOLDS}, "best_length": 109.0, "final": final,
           "gait": {"gait": "hopping"}, "last_step": 400_000, "last_wall_s": 1800.0}
    old = {**run, "final": {k: v for k, v in final.items() if k != "end_reasons"}}  # a cache from before the column
    rows = ttr.table({"variants": {"default": {"1": run, "2": old}}}).splitlines()
    assert all(r.count("|") == rows[0].count("|") for r in rows)
    assert "| 109 | 108 | zdot in stance ×3, time limit ×2 | 1.06 | 1.16 | hopping |" in rows[2]
    assert "| 109 | 108 | — | 1.06 |" in rows[3]


def test_provenance_tells_cpus_of_one_name_apart_by_family_and_model(tmp_path):
    """Two virtual machines that both say "AMD EPYC" (Zen 4: family 25; Zen 5: family 26) round
    differently, so the recorded cpu names the first processor's family and model."""
    from symslip.sac.provenance import cpu_model

    entry = "processor\t: {i}\nvendor_id\t: AuthenticAMD\ncpu family\t: {f}\nmodel\t\t: {m}\nmodel name\t: AMD EPYC\n\n"
    zen4, zen5 = tmp_path / "zen4", tmp_path / "zen5"
    zen4.write_text(entry.format(i=0, f=25, m=17) + entry.format(i=1, f=26, m=2))
    zen5.write_text(entry.format(i=0, f=26, m=2))
    assert cpu_model(zen4) == "AMD EPYC (cpu family 25, model 17)"
    assert cpu_model(zen5) == "AMD EPYC (cpu family 26, model 2)"
    bare = tmp_path / "bare"
    bare.write_text("processor\t: 0\nmodel name\t: Some CPU\n")
    assert cpu_model(bare) == "Some CPU"


def test_time_to_run_names_the_machines_that_trained_each_seed(tmp_path):
    from symslip.sac import provenance

    ttr = load_time_to_run()
    rng = torch.get_rng_state()
    here = provenance.provenance(0, 2)
    assert torch.equal(rng, torch.get_rng_state())  # its matmul probe leaves a run's random numbers alone
    other = {**here, "cpu": "Other CPU", "cpu_capability": "AVX512", "step": 20_000}
    runs = {name: tmp_path / name for name in ("a", "b", "c")}
    for run in runs.values():
        run.mkdir()
    provenance.record(runs["a"], here)
    provenance.record(runs["b"], here)
    provenance.record(runs["b"], other)  # resumed on another machine
    summary = {"variants": {"default": {"0": {"run": str(runs["a"])}, "1": {"run": str(runs["b"])}},
                            "none": {"0": {"run": str(runs["c"])}}}}
    line = ttr.machines(summary)
    kind = f"{here['cpu']} ({here['cpu_capability']}, {here['cores']} cores, torch {torch.__version__})"
    assert f"{kind}: default 0;" in line
    assert f"{kind} then Other CPU (AVX512, {here['cores']} cores, torch {torch.__version__}): default 1;" in line
    assert line.endswith("not recorded (trained before provenance.json): none 0.")
    assert here["matmul_gflops"] > 0 and here["load_average"] >= 0
    assert here["symslip"]["version"] == symslip.__version__  # the code that ran, not a stale install's metadata
    state = ttr.machine_state(summary)  # run b's two starts, run c none
    assert state.startswith("Machine state at each start") and "none 0" not in state
    assert f"default 0: {here['matmul_gflops']:.0f} GFLOP/s, load {here['load_average']:.1f} |" in state
    assert state.count("GFLOP/s") == 3


def test_gait_spread_compares_groups_over_the_seeds_with_a_gait(tmp_path):
    spec = importlib.util.spec_from_file_location("gait_spread", ROOT / "experiments" / "gait_spread.py")
    gs = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gs)
    profile = {"phase": [0.0, 1.0], "mean": [[0.0] * 6, [1.0] * 6], "std": [[0.0] * 6] * 2}

    def run(group, seed, length, gait):
        d = tmp_path / group / f"seed{seed}"
        d.mkdir(parents=True)
        (d / "policy.pt").write_bytes(b"")
        (d / "summary.json").write_text(json.dumps({"final": {"episode_length": length}}))
        props = {"episode_length": length, "upright_fraction": 1.0, **gait}
        (d / "gait.json").write_text(json.dumps({"properties": props, "profile": profile}))  # newer than policy.pt

    run("slip", 0, 1000.0, {"periodicity_z": 0.9, "contact_corr_diagonal": 0.8, "gait": "trot"})
    run("slip", 1, 1000.0, {"periodicity_z": 0.7, "contact_corr_diagonal": 0.6, "gait": "trot"})
    run("const", 0, 1000.0, {"periodicity_z": -0.4, "contact_corr_diagonal": 0.1, "gait": "pronk"})
    run("const", 1, 40.0, {})  # too short to have a gait: counted as trained, not measured
    groups = {label: gs.load_group(tmp_path / label) for label in ("slip", "const")}
    stats = {label: gs.group_stats(runs) for label, runs in groups.items()}
    assert stats["slip"]["properties"]["periodicity_z"]["mean"] == pytest.approx(0.8)
    assert stats["slip"]["properties"]["periodicity_z"]["std"] == pytest.approx(0.1)
    rows = gs.table(stats).splitlines()
    assert all(r.count("|") == rows[0].count("|") for r in rows)
    assert rows[2].startswith("| slip | 2 / 2 | 1e+03 ± 0 |") and "| 0.8 ± 0.1 |" in rows[2]
    assert "diagonal +0.70 ± 0.10" in rows[2] and rows[2].endswith("| trot ×2 |")
    assert rows[3].startswith("| const | 1 / 2 | 520 ± 4.8e+02 |") and rows[3].endswith("| pronk ×1 |")
    gs.plot_profiles(groups, tmp_path)
    gs.plot_properties(groups, tmp_path)
    assert (tmp_path / "profiles.png").is_file() and (tmp_path / "properties.png").is_file()
    from symslip.analysis.evaluate import write_video

    red = np.zeros((4, 48, 80, 3), np.uint8)
    red[..., 0] = 255
    write_video(list(red), tmp_path / "slip" / "seed0" / "gait.mp4", fps=25)
    write_video(list(red[:2]), tmp_path / "const" / "seed0" / "gait.mp4", fps=25)  # ended early
    video = gs.seed_mosaic(groups, {"slip": tmp_path / "slip", "const": tmp_path / "const"}, tmp_path)
    frames = np.asarray(imageio.mimread(video))
    assert frames.shape[:3] == (4, 48, 48)  # 2 groups × 1 column of 24 × 40 tiles, padded to 16s; the longest clip
    tile = (slice(14, 22), slice(20, 36))  # below the label
    assert frames[0, 24:][tile][..., 0].mean() > 200 > frames[0, 24:][tile][..., 1].mean()  # const seed 0: red
    assert abs(frames[3, 24:][tile].astype(int)[..., 0] - frames[3, 24:][tile][..., 1]).mean() < 10  # greyed
    with pytest.raises(FileNotFoundError, match="no seed\\*/summary.json"):
        gs.parse_group(f"empty={tmp_path / 'nothing'}")


def test_episode_trace_follows_an_episode_to_its_end(tmp_path):
    """The committed Bolt stance-bound policy: its trace ends where evaluate() says, with its reason."""
    import csv as _csv

    from symslip.analysis.evaluate import evaluate

    trace = load_experiment("episode_trace")
    run = ROOT / "experiments/results/gaits/bolt_1.05/gait_sbound/seed0"
    tr = trace.trace(run, episode=0)
    result = evaluate(run, episodes=1)
    assert len(tr["rows"]) == result["episode_lengths"][0] < 1000
    assert tr["end"] == next(iter(result["end_reasons"]))
    png = trace.plot(tr, tmp_path / "trace.png")
    rows = list(_csv.DictReader(open(trace.write_csv(tr, tmp_path / "trace.csv"))))
    assert png.stat().st_size > 10_000 and len(rows) == len(tr["rows"])
    assert {int(r["contact_FR_FOOT"]) for r in rows} == {0}  # the other leg never lands (README, Gaits)
    # foot y − CoM y: at the start (a flight posture near the nominal one, mirror-symmetric up to the
    # reset noise) the left foot is on the +y side, the right one on −y, as far out
    dy = float(rows[0]["dy_FL_FOOT"]), float(rows[0]["dy_FR_FOOT"])
    assert dy[0] > 0.05 and dy[1] < -0.05 and abs(dy[0] + dy[1]) < 0.03
