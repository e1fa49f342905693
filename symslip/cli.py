"""The ``symslip`` command: inspect symmetry, plot SLIP references, train, evaluate, report."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _symmetry_report(args) -> dict:
    from symslip.groups import analyse_robot, group_name
    from symslip.robots import load_robot, robot_from_urdf

    robot = robot_from_urdf(args.urdf) if args.urdf else load_robot(args.robot)
    strict, dynamic_tol = getattr(args, "strict", False), getattr(args, "dynamic_tol", 0.05)
    rs = analyse_robot(robot, tol=args.tol, dynamic_tol=dynamic_tol, strict=strict)
    return {
        "robot": robot.name,
        "urdf": str(robot.urdf_path),
        "group": group_name(rs.group),
        "order": rs.group.order,
        "elements": list(rs.group.names),
        "joint_names": list(robot.joint_names),
        "feet": list(robot.feet),
        "tolerance": args.tol,
        "dynamic_tolerance": dynamic_tol,
        "strict": strict,
        "classification": rs.classification,
        "generators": {r.name: {"classification": r.classification, "perm": r.perm.tolist(),
                                "sign": r.sign.astype(int).tolist(), "feet_perm": r.feet_perm.tolist(),
                                "residual": r.residual, "worst": r.worst, "residuals": r.residuals,
                                "where": r.where} for r in rs.accepted},
        "rejected": {r.name: {"classification": r.classification, "stage": r.stage, "reason": r.reason,
                              "residual": r.residual, "residuals": r.residuals, "where": r.where}
                     for r in rs.rejected},
        "observation": rs.locomotion_layout().describe(),
    }


def _print_symmetry(rep: dict) -> None:
    print(f"{rep['robot']}: symmetry group {rep['group']} (order {rep['order']}), URDF {rep['urdf']}")
    names = rep["joint_names"]
    for name, gen in rep["generators"].items():
        kind = ("exact: kinematics, limits and inertials mirror" if gen["classification"] == "exact" else
                "approximate: kinematics and limits mirror exactly, inertials within "
                f"{rep['dynamic_tolerance']:g} (the simulation averages them over the group)")
        print(f"\n  {name} reflection, {kind}; largest dynamic residual {gen['worst']}")
        for i, j in enumerate(names):
            s = "+" if gen["sign"][i] > 0 else "-"
            print(f"    {j:>10} -> {s}{names[gen['perm'][i]]}")
        if rep["feet"]:
            print("    feet: " + ", ".join(f"{f}->{rep['feet'][gen['feet_perm'][i]]}" for i, f in enumerate(rep["feet"])))
    for name, rej in rep["rejected"].items():
        label = "left out (strict mode)" if rej["stage"] == "strict" else "rejected"
        print(f"\n  {name} reflection {label}: {rej['reason']}")
    if not rep["generators"]:
        print("\n  no reflection symmetry verified: the group is trivial")
    print("\n  observation layout: " + ", ".join(f"{f['field']}[{f['slice'][0]}:{f['slice'][1]}]:{f['rep']}"
                                               for f in rep["observation"]))


def cmd_symmetry(args) -> int:
    from symslip.groups import analyse_robot
    from symslip.groups.morphosymm import check_morphosymm, morphosymm_yaml, read_morphosymm
    from symslip.robots import load_robot, robot_from_urdf

    if args.morphosymm is not None or args.check_morphosymm is not None:
        robot = robot_from_urdf(args.urdf) if args.urdf else load_robot(args.robot)
        rs = analyse_robot(robot, tol=args.tol, dynamic_tol=args.dynamic_tol, strict=args.strict)
        if args.check_morphosymm is not None:
            check = check_morphosymm(rs, read_morphosymm(args.check_morphosymm))
            print(f"{robot.name} vs MorphoSymm config {args.check_morphosymm}: "
                  f"{'agrees' if check.agrees else 'DISAGREES'}\n{check}")
            return 0 if check.agrees else 1
        text = morphosymm_yaml(rs)
        if args.morphosymm == "-":
            print(text, end="")
        else:
            Path(args.morphosymm).write_text(text)
            print(f"MorphoSymm config of {robot.name} ({rs.group.order} elements) -> {args.morphosymm}")
        return 0
    rep = _symmetry_report(args)
    if args.json:
        print(json.dumps(rep, indent=2))
    else:
        _print_symmetry(rep)
    return 0


def cmd_slip(args) -> int:
    """Reference SLIP gait of a robot at a speed: figures (JSON) and the Fig. 3 plot."""
    from symslip.robots import load_robot
    from symslip.robots.capacity import leg_capacity
    from symslip.slip import SlipParams, feasible_gait, force_profile, gait_summary, make_bound, periodic_gait, reference

    robot = load_robot(args.robot)
    capacity = leg_capacity(robot)
    params = SlipParams(mass=robot.mass, r0=robot.r0, n_stance_legs=robot.n_stance_legs, k_rel=args.k_rel)
    if getattr(args, "feasible", False):  # the family member the legs can best push (k_rel, apex searched)
        gait = feasible_gait(params, args.speed, capacity).gait
        params, apex_height = gait.params, gait.apex_height_rel
    else:
        apex_height = args.apex_height
        gait = periodic_gait(params, args.speed, apex_height=apex_height)
    summary = {"robot": robot.name, "speed": args.speed, "reference": "feasible" if getattr(args, "feasible", False)
               else "paper", "k_rel": params.k_rel, "apex_height_rel": apex_height, **gait_summary(gait),
               **force_profile(gait, capacity).summary(capacity.weight)}
    if args.plot:
        from symslip.analysis.slip_plot import plot_reference

        ref = reference(params, args.speed, 1.0 / args.control_hz, horizon_s=4 * gait.period,
                        apex_height=apex_height)
        summary["plot"] = str(plot_reference(ref, make_bound(args.bound, ref, args.epsilon), args.plot))
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"{robot.name} SLIP running gait at {args.speed:+.3f} m/s (m = {robot.mass:.3f} kg, r0 = {robot.r0} m)")
        for key, value in summary.items():
            if key not in ("robot", "speed"):
                print(f"  {key:>22}: {value:.6g}" if isinstance(value, float) else f"  {key:>22}: {value}")
    return 0


def cmd_card(args) -> int:
    """Write a starting robot card from a URDF, or check a card against its URDF (--check)."""
    from symslip.envs import SimConfig
    from symslip.groups import analyse_robot, group_name
    from symslip.robots import load_robot
    from symslip.robots.capacity import leg_capacity
    from symslip.robots.card import MAX_FORCE_RATIO, ElementMap, card_problems, card_yaml, draft_card
    from symslip.slip import (DEFAULT_APEX_HEIGHT, NoGaitError, SlipParams, feasible_reference_params, force_profile,
                              periodic_gait)

    def reflections(robot):
        rs = analyse_robot(robot)
        return group_name(rs.group), [ElementMap(name, *rs.group.joint_map(k, robot.n_joints),
                                                 rs.group.feet_map(k, len(robot.feet)))
                                      for k, name in enumerate(rs.group.names)]

    radius = SimConfig().foot_radius
    if args.check is None:
        if args.urdf is None:
            raise ValueError("card: give a URDF to write a card for, or --check CARD")
        named = {}

        def elements(robot):
            named["group"], out = reflections(robot)
            return out
        card = draft_card(args.urdf, elements, feet=args.feet, leg_fraction=args.leg_fraction, foot_radius=radius,
                          out=args.out)
        text = card_yaml(card, args.leg_fraction, radius)
        if args.out is None:
            print(text, end="")
        else:
            args.out.write_text(text)
            print(f"card of {card['name']} ({len(card['feet'])} feet, group {named['group']}, r0 = {card['r0']} m, speeds "
                  f"{card['speeds']} m/s) -> {args.out}; check it with `symslip card --check {args.out}`")
        return 0
    robot = load_robot(args.check)
    group, elements = reflections(robot)
    capacity = leg_capacity(robot)
    ratios, problems, forces = {}, [], []
    for speed in robot.speeds:  # the paper's SLIP, and where its legs cannot push it the feasible member
        try:
            gait = periodic_gait(SlipParams(mass=robot.mass, r0=robot.r0, n_stance_legs=robot.n_stance_legs), speed)
            ratios[speed] = force_profile(gait, capacity).worst_ratio
            forces.append(f"{ratios[speed]:.2f} at {speed:g} m/s")
            if ratios[speed] > MAX_FORCE_RATIO:
                k_rel, apex = feasible_reference_params(robot.mass, robot.r0, robot.n_stance_legs, speed, capacity)
                params = SlipParams(mass=robot.mass, r0=robot.r0, n_stance_legs=robot.n_stance_legs, k_rel=k_rel)
                ratios[speed] = min(ratios[speed], force_profile(periodic_gait(params, speed, apex_height=apex),
                                                                 capacity).worst_ratio)
                forces[-1] += f" (feasible member {ratios[speed]:.2f})"
        except (NoGaitError, ValueError) as exc:
            problems.append(f"speeds: no SLIP gait the legs can be measured on at {speed:g} m/s: {exc}")
    problems += card_problems(robot, elements, DEFAULT_APEX_HEIGHT, radius, ratios, MAX_FORCE_RATIO)
    forces = ", ".join(forces) or "none"
    print(f"{robot.name} ({args.check}): group {group}, {len(robot.feet)} feet, r0 = {robot.r0} m, "
          f"worst force ratio {forces}")
    for p in problems:
        print(f"  problem: {p}")
    print(f"  {len(problems)} problem(s)" if problems else "  no problems")
    return 1 if problems else 0


def cmd_report(args) -> int:
    from symslip.analysis.report import make_report, remark_claims

    if args.claims_only:
        page = remark_claims(args.experiment)
    else:
        page = make_report(args.experiment, steps=args.steps, include=tuple(args.include))
    print(f"report: {page}")
    return 0


COMMITTED = Path(__file__).resolve().parents[1] / "experiments/results"
RUNNING_POLICY = COMMITTED / "time_to_run_bolt_1.05/seed1/policy.pt"
"""A committed policy that runs on alternating legs: Bolt at 1.05 m/s, the default preset's seed 1 of its
time-to-run measurement (a 1 000-step evaluation at 120k env steps, 5.5 min on the idle 2-core machine)."""
TROT_POLICY = COMMITTED / "levers/leg_reward/solo_0.96_leg0/seed1/policy.pt"
"""A committed policy that trots: Solo at 0.96 m/s, seed 1 of the default preset as it was before the trot
levers took the leg reward (85k env steps, 4.7 min on the idle 2-core machine; 1 000 steps in 5 of 5 fresh
episodes)."""


def cmd_demo(args) -> int:
    """The main job: symmetry of both robots, Bolt's SLIP reference, a short symmetric SAC run on
    Bolt, its best periodically evaluated policy against a random one on fresh starts, a reward-curve
    plot and a gait video; then a committed policy (``--policy``) trained longer that stays inside
    its SLIP bound, with its video, and a committed Solo policy that trots (``--trot``), with its
    video and ground reaction forces."""
    import logging

    import numpy as np
    import torch

    from symslip.analysis.curves import plot_curves
    from symslip.analysis.evaluate import evaluate, random_policy_lengths
    from symslip.analysis.gait import describe_gait
    from symslip.sac import preset_config, train
    from symslip.sac.checkpoint import latest_checkpoint, load_checkpoint
    from symslip.sac.trainer import BEST_POLICY

    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    for robot in ("bolt", "solo"):
        _print_symmetry(_symmetry_report(argparse.Namespace(robot=robot, urdf=None, tol=1e-3)))
        print()
    cmd_slip(argparse.Namespace(robot="bolt", speed=1.05, apex_height=1.05, k_rel=10.7, control_hz=200.0,
                                bound="slip", epsilon=None, plot=out / "slip_reference.png", json=False))
    logging.getLogger("torchrl").setLevel(logging.WARNING)
    torch.set_num_threads(1)
    config = preset_config("default", robot="bolt", speed=1.05, bound="slip",
                           total_steps=args.steps, warmup_steps=min(5000, args.steps // 4), seed=0,
                           checkpoint_interval=10_000, log_interval=1000, eval_interval=2000,
                           curriculum_steps=args.steps // 2, time_limit_s=args.time_limit)
    run = out / "bolt_equivariant"
    print(f"\ntraining equivariant SAC (default preset) on Bolt at 1.05 m/s for {args.steps} steps "
          f"(at most {args.time_limit:.0f} s) -> {run}")
    train(config, run, resume=latest_checkpoint(run) is not None)
    plot_curves(run / "metrics.csv", run / "curves.png")
    best = run / BEST_POLICY  # the policy of the best periodic evaluation (3 validation starts)
    chosen = load_checkpoint(best) if best.is_file() else None
    if chosen is not None:
        print(f"best periodic evaluation: step {chosen['step']}, mean episode length {chosen['eval']['length']:.1f}")
    print("evaluating it on 5 fresh starts, and a random policy on the same starts ...")
    result = evaluate(best if chosen is not None else run, episodes=5, video=out / "gait.gif")
    (out / "eval.json").write_text(json.dumps(result, indent=2))
    lengths = random_policy_lengths(config, episodes=5)  # on the same evaluation starts
    cot = result["cost_of_transport"]
    print(f"  trained policy: episode length {result['episode_length']:.1f} steps (random policy "
          f"{np.mean(lengths):.1f}), forward speed {result['forward_speed']:.2f} m/s, cost of transport "
          f"{'n/a' if cot is None else f'{cot:.2f}'}, symmetry error {result['symmetry_error']:.1e}")
    print(f"  reward curve {run / 'curves.png'}, gait video {result['video']}, SLIP reference {out / 'slip_reference.png'}")
    if args.policy is None or not Path(args.policy).is_file():
        print(f"no committed policy at {args.policy}: skipping the running example")
        return 0
    print(f"\nthe paper's gait, a committed Bolt policy trained longer: {args.policy}")
    ran = evaluate(Path(args.policy), episodes=1, video=out / "running.mp4", grf=out / "running_grf.png")
    (out / "running_eval.json").write_text(json.dumps(ran, indent=2))
    print(f"  {ran['robot']}: {ran['episode_length']:.0f} steps inside the SLIP bound (of at most "
          f"{ran['max_episode_steps']}), forward speed {ran['forward_speed']:.2f} m/s, symmetry error "
          f"{ran['symmetry_error']:.1e}, gait {describe_gait(ran['gait'])}; video {ran['video']}, forces {ran['grf']}")
    if args.trot is not None and Path(args.trot).is_file():
        print(f"\nthe paper's gait, a committed Solo policy that trots: {args.trot}")
        trot = evaluate(Path(args.trot), episodes=1, video=out / "trot.mp4", grf=out / "trot_grf.png")
        (out / "trot_eval.json").write_text(json.dumps(trot, indent=2))
        print(f"  {trot['robot']}: {trot['episode_length']:.0f} steps inside the SLIP bound, gait "
              f"{describe_gait(trot['gait'])}; video {trot['video']}, forces {trot['grf']}")
    return 0


_TRAIN_FLAGS = {"robot": "robot", "speed": "speed", "bound": "bound", "epsilon": "epsilon",
                "symmetry": "symmetry", "steps": "total_steps", "seed": "seed"}


def _typed(key: str, value, annotation: str):
    """``value`` (parsed as JSON where it was) as the SACConfig field ``key`` of type ``annotation``
    (the dataclass's annotation string), or ValueError saying what the field expects."""
    kinds = {a.strip() for a in annotation.split("|")}
    if value is None and "None" in kinds:
        return None
    if "tuple[int, ...]" in kinds:  # hidden: [256, 256], 256 or "256,256"
        items = value if isinstance(value, list) else [value] if isinstance(value, int) else str(value).split(",")
        try:
            out = [json.loads(v) if isinstance(v, str) else v for v in items]
        except json.JSONDecodeError:
            out = None
        if out and all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in out):
            return out
        raise ValueError(f"field {key} expects positive integers such as [256,256] or 256,256")
    if "tuple[float, float]" in kinds:  # a range: [0.5,1.2] or 0.5,1.2
        items = value if isinstance(value, list) else str(value).split(",")
        try:
            out = [float(v) for v in items if not isinstance(v, bool)]
        except (TypeError, ValueError):
            out = []
        if len(out) == 2 == len(items):
            return out
        raise ValueError(f"field {key} expects two numbers such as [0.5,1.2] or 0.5,1.2")
    if "bool" in kinds and isinstance(value, bool):
        return value
    if "int" in kinds and isinstance(value, (int, float)) and not isinstance(value, bool) and float(value).is_integer():
        return int(value)  # 1e6 is an integer too
    if "float" in kinds and isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value) if isinstance(value, int) else value
    if "str" in kinds:
        return value if isinstance(value, str) else json.dumps(value)
    if "dict" in kinds and isinstance(value, dict):
        return value
    raise ValueError(f"field {key} expects {annotation}")


def parse_set(items: list[str], what: str = "--set") -> dict:
    """key=value pairs (values parsed as JSON when they are, else kept as strings), each SACConfig
    field's value checked against and converted to the field's type (ValueError naming the field);
    other keys pass through (SACConfig names them as unknown)."""
    import dataclasses

    from symslip.sac.config import SACConfig

    types = {f.name: str(f.type) for f in dataclasses.fields(SACConfig)}
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"{what} expects key=value, got {item!r}")
        try:
            parsed = json.loads(value)
        except json.JSONDecodeError:
            parsed = value
        try:
            out[key] = _typed(key, parsed, types[key]) if key in types else parsed
        except ValueError as exc:
            raise ValueError(f"{what} {item}: could not parse it: {exc}") from None
    return out


def print_config(config, sources: dict[str, str]) -> None:
    """One line per SACConfig field: its value (JSON) and the layer that set it."""
    values = config.to_dict()
    print(f"{'field':<20} {'value':<28} set by")
    for key, value in values.items():
        print(f"{key:<20} {json.dumps(value, separators=(',', ':')):<28} {sources[key]}")


def parse_seeds(text: str) -> list[int]:
    """``0-4`` or ``0,1,2`` (or both: ``0-2,7``) -> the seeds; ValueError naming a bad item."""
    seeds: list[int] = []
    for item in text.split(","):
        first, dash, last = item.strip().partition("-")
        if not first.isdigit() or (dash and not last.isdigit()):
            raise ValueError(f"--seeds {text}: {item!r} is no seed or range (e.g. 0-4 or 0,1,2)")
        seeds += list(range(int(first), int(last) + 1)) if dash else [int(first)]
    if len(set(seeds)) != len(seeds) or not seeds:
        raise ValueError(f"--seeds {text}: the seeds must be distinct")
    return seeds


def _stop_on_sigterm() -> None:
    import signal

    def stop(signum, frame):  # a job killed with SIGTERM (kill, schedulers) stops as Ctrl-C does
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, stop)


def _train_batch(config, seeds: list[int], out: Path, resume: bool, progress: bool) -> int:
    """``symslip train --seeds``: the seeds in one process (:mod:`symslip.sac.seed_batch`), OUT/seed<s>."""
    from symslip.analysis.curves import plot_curves
    from symslip.sac.seed_batch import train_seeds

    _stop_on_sigterm()
    try:
        batch = train_seeds(config, seeds, out, resume=resume, progress=progress)
    except KeyboardInterrupt:
        print(f"\nsymslip train: interrupted; continue with `symslip train --resume {out}` "
              f"(each seed from its latest checkpoint)", file=sys.stderr)
        return 130
    for trainer, reason in zip(batch.trainers, batch.stop_reasons):
        if reason != "diverged":
            plot_curves(trainer.run_dir / "metrics.csv", trainer.run_dir / "curves.png")
        print(f"seed {trainer.config.seed}: {reason} at {trainer.step} steps -> {trainer.run_dir}")
    return 1 if "diverged" in batch.stop_reasons else 0


def cmd_train(args) -> int:
    """Train symmetric SAC (or continue a run with --resume DIR)."""
    import logging

    import torch

    from symslip.analysis.curves import plot_curves
    from symslip.sac import DEFAULT_PRESET, SACConfig, TrainingDiverged, latest_checkpoint, load_run_config, train
    from symslip.sac.presets import resolve_preset

    logging.getLogger("torchrl").setLevel(logging.WARNING)  # its buffer-allocation note goes to stdout
    torch.set_num_threads(1)  # while it builds; the run then takes SACConfig.threads (Trainer.run)
    given = {field: getattr(args, flag) for flag, field in _TRAIN_FLAGS.items() if getattr(args, flag) is not None}
    given.update(parse_set(args.set))
    if args.resume is not None and (args.preset is not None or args.config is not None):
        raise ValueError("train: --preset and --config start a new run; a resumed run keeps its own config")
    if args.preset is not None and args.config is not None:
        raise ValueError("train: give --preset or --config, not both")
    run_dir = args.resume if args.resume is not None else args.out
    if args.seeds is not None and (args.seed is not None or args.resume is not None):
        raise ValueError("train: --seeds trains a new batch of seeds; give neither --seed nor --resume with it "
                         "(a batch folder resumes with --resume DIR alone)")
    batch_dirs = sorted(args.resume.glob("seed*/config.json")) if args.resume is not None else []
    if args.resume is not None and not (args.resume / "config.json").exists() and batch_dirs:
        base = SACConfig.from_dict({**load_run_config(batch_dirs[0].parent).to_dict(), **given})
        return _train_batch(base, [load_run_config(p.parent).seed for p in batch_dirs], args.resume, True,
                            not args.no_progress)
    if args.resume is not None or args.config is not None:
        path = args.resume if args.resume is not None else args.config
        if args.resume is None and not path.exists():
            raise FileNotFoundError(f"train: --config {path}: no such file or folder")
        base = load_run_config(path) if path.is_dir() else SACConfig.load(path)
        config = SACConfig.from_dict({**base.to_dict(), **given})
        origin = f"{'run' if args.resume is not None else 'config'} {path}"
        sources = {key: "given" if key in given else origin for key in config.to_dict()}
    else:
        config, sources = resolve_preset(args.preset or DEFAULT_PRESET, **given)
    if args.print_config:
        print_config(config, sources)
        return 0
    if run_dir is None:
        raise ValueError("train: give --out DIR for a new run, or --resume DIR to continue one")

    if args.seeds is not None:
        return _train_batch(config, parse_seeds(args.seeds), run_dir, False, not args.no_progress)
    _stop_on_sigterm()
    try:
        trainer = train(config, run_dir, resume=args.resume is not None, progress=not args.no_progress)
    except TrainingDiverged as exc:
        print(f"symslip train: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"\nsymslip train: interrupted; continue with `symslip train --resume {run_dir}` "
              f"(from {latest_checkpoint(run_dir)})", file=sys.stderr)
        return 130
    plot_curves(Path(run_dir) / "metrics.csv", Path(run_dir) / "curves.png")
    print(f"trained {trainer.step} steps, {trainer.collector.next_episode} episodes -> {run_dir} "
          f"(policy.pt, metrics.csv, curves.png, tb/)")
    return 0


SIMULATORS = ("pybullet", "mujoco")  # symslip eval --simulator


def cmd_eval(args) -> int:
    """Evaluate a run's policy: episode length, return, speed, cost of transport, symmetry error, gait, video."""
    from symslip.analysis.evaluate import describe_end_reasons, evaluate
    from symslip.analysis.gait import describe_gait

    if args.episodes < 1:
        raise ValueError(f"--episodes must be a positive integer, got {args.episodes}")
    overrides = {k: v for k, v in (("robot", args.robot), ("speed", args.speed)) if v is not None}
    episode = args.video_episode if args.video_episode == "longest" else int(args.video_episode)
    if args.simulator not in SIMULATORS:
        raise ValueError(f"unknown --simulator {args.simulator!r}; valid: {', '.join(SIMULATORS)}")
    env_fn = None
    if args.simulator == "mujoco":
        from symslip.envs.mujoco_sim import mujoco_env_factory

        env_fn = mujoco_env_factory()
    result = evaluate(args.run, episodes=args.episodes, video=args.video, video_episode=episode, seed=args.seed,
                      grf=args.grf, env_fn=env_fn, **overrides)
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    cot = result["cost_of_transport"]
    print(f"{result['run']} ({result['robot']}, {result['episodes']} episodes from seed {result['seed']}, "
          f"{args.simulator})\n"
          f"  episode length    {result['episode_length']:.1f} steps "
          f"({sum(n >= result['max_episode_steps'] for n in result['episode_lengths'])} of {result['episodes']} "
          f"inside the bound to {result['max_episode_steps']})\n"
          f"  return            {result['return']:.2f}\n"
          f"  forward speed     {result['forward_speed']:.3f} m/s\n"
          f"  cost of transport {'n/a (no forward progress)' if cot is None else f'{cot:.3f}'}\n"
          f"  symmetry error    {result['symmetry_error']:.2e}\n"
          f"  episodes ended by {describe_end_reasons(result['end_reasons'])}")
    if "gait" in result:
        g = result["gait"]
        skipped = f"; {len(g['skipped'])} episode(s) too short to measure" if g["skipped"] else ""
        print(f"  gait              {describe_gait(g)}{skipped}")
    if "grf" in result:
        print(f"  GRF figure        {result['grf']} (episode {result['grf_episode']})")
    if "video" in result:
        note = " (GIF: install imageio-ffmpeg for mp4)" if str(args.video).endswith(".mp4") and \
            result["video"].endswith(".gif") else ""
        print(f"  video             {result['video']}{note}")
    return 0


def cmd_robustness(args) -> int:
    """Survival, SLIP-bound criterion, speed error and gait class of policies under perturbations."""
    from symslip.analysis.perturbations import parse_perturbation
    from symslip.analysis.robustness import run_robustness

    perturb = [parse_perturbation(p) for p in args.perturb]
    result = run_robustness(args.run, perturb, args.episodes, args.seed, args.out, args.steps,
                            push_step=args.push_step, push_every_s=args.push_every,
                            correlation_length=args.correlation_length)
    for r in result["rows"]:
        err = "n/a" if r["speed_error"] is None else f"{r['speed_error']:+.3f} m/s"
        peak = "n/a" if r["peak_pitch"] is None else f"{r['peak_pitch']:.2f} rad"
        print(f"{r['policy']:<28} {r['perturbation']:>13} {r['magnitude']:>7g}  survived {r['survived']:>3}/{r['episodes']}"
              f"  inside bound {r['inside_bound']:>3}  gait kept {r['gait_kept']:>3}  speed error {err}"
              f"  fell by height/pitch/roll {r['fell_by_height']}/{r['fell_by_pitch']}/{r['fell_by_roll']}"
              f"  peak |pitch| {peak} (median)")
    print(f"tables {result['csv']}, {result['json']}; survival curves {result['figure']}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from symslip.sac.presets import DEFAULT_PRESET, PRESET_HELP, PRESETS
    from symslip.seeds import EVAL_SEED, TEST_SEED

    p = argparse.ArgumentParser(prog="symslip", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("symmetry", help="derive and verify a robot's reflection symmetry group")
    s.add_argument("robot", nargs="?", help="robot card name or card path (e.g. bolt, solo); required unless --urdf")
    s.add_argument("--urdf", type=Path, help="analyse any floating-base URDF instead of a card")
    s.add_argument("--tol", type=float, default=1e-3,
                   help="dynamic residuals up to this make a reflection exact (default 1e-3)")
    s.add_argument("--dynamic-tol", type=float, default=0.05,
                   help="dynamic residuals up to this make a kinematically exact reflection approximate (default 0.05)")
    s.add_argument("--strict", action="store_true", help="build the group from exact reflections only")
    s.add_argument("--json", action="store_true", help="machine-readable output")
    s.add_argument("--morphosymm", nargs="?", const="-", metavar="FILE",
                   help="write the group as a MorphoSymm robot config (to FILE, default stdout)")
    s.add_argument("--check-morphosymm", type=Path, metavar="CONFIG",
                   help="check a MorphoSymm robot config (YAML) against the URDF; exit 1 if they disagree")
    s.set_defaults(func=cmd_symmetry)

    sl = sub.add_parser("slip", help="periodic SLIP reference gait of a robot at a target speed")
    sl.add_argument("robot", help="robot card name or path")
    sl.add_argument("--speed", type=float, required=True, help="signed target forward speed [m/s] (required)")
    sl.add_argument("--apex-height", type=float, default=1.05, help="apex CoM height in units of r0")
    sl.add_argument("--k-rel", type=float, default=10.7, help="relative leg stiffness k_rel")
    sl.add_argument("--control-hz", type=float, default=200.0)
    sl.add_argument("--bound", default="slip", help="bound drawn in the plot: slip or const")
    sl.add_argument("--epsilon", type=float, default=None, help="bound size (default 0.75 slip, 2.0 const)")
    sl.add_argument("--plot", type=Path, help="write the Fig.-3-style PNG here")
    sl.add_argument("--json", action="store_true")
    sl.add_argument("--feasible", action="store_true",
                    help="show the orbit-family member (k_rel, apex height searched) with the smallest worst ratio of "
                         "leg force demanded to the leg's torque-limited capacity, instead of the paper's reference")
    sl.set_defaults(func=cmd_slip)

    c = sub.add_parser("card", help="write a starting robot card from a URDF, or check a card (--check)")
    c.add_argument("urdf", nargs="?", type=Path, help="a floating-base robot's URDF")
    c.add_argument("--out", type=Path, help="write the card here (default: print it)")
    c.add_argument("--feet", nargs="+", metavar="LINK", help="the foot links (default: the leg chains' leaf links)")
    c.add_argument("--leg-fraction", type=float, default=0.75,
                   help="hip-to-foot distance of the nominal posture, in units of the leg's reach (default 0.75)")
    c.add_argument("--check", type=Path, metavar="CARD",
                   help="check a card against its URDF, its group and its SLIP gaits; exit 1 on problems")
    c.set_defaults(func=cmd_card)

    r = sub.add_parser("report", help="figures and a Markdown page for an experiment folder")
    r.add_argument("experiment", type=Path, help="folder with trials/*/ (from experiments/bolt.py or solo.py)")
    r.add_argument("--steps", type=int, default=1000, help="length of the gait-analysis rollout per trial")
    r.add_argument("--include", type=Path, action="append", default=[], metavar="RUN",
                   help="also a run folder trained elsewhere (or a folder of them) whose configuration "
                        "matches a trial's, e.g. a time-to-run seed (repeatable)")
    r.add_argument("--claims-only", action="store_true",
                   help="check the paper's claims again on the folder's report/trials.json (a committed cell needs "
                        "no trial folders) and rewrite the claims section and claims.json")
    r.set_defaults(func=cmd_report)

    d = sub.add_parser("demo", help="the README's main job")
    d.add_argument("--out", type=Path, default=Path("runs/demo"), help="output folder")
    d.add_argument("--steps", type=int, default=40_000, help="training env steps")
    d.add_argument("--time-limit", type=float, default=120.0, help="training wall-clock cap [s]")
    d.add_argument("--policy", type=Path, default=RUNNING_POLICY,
                   help="a trained policy.pt evaluated (one episode, video, GRF figure) at the end (default: a committed Bolt run)")
    d.add_argument("--trot", type=Path, default=TROT_POLICY,
                   help="then a trotting policy.pt (one episode, video, GRF figure; default: a committed Solo one)")
    d.set_defaults(func=cmd_demo)

    t = sub.add_parser("train", help="train symmetric SAC; --resume DIR continues a killed run")
    t.add_argument("--robot", help="robot card name or path (default bolt)")
    t.add_argument("--speed", type=float, help="target forward speed, m/s (default 1.05)")
    t.add_argument("--bound", metavar="slip|const",
                   help="episode bound: slip (around the SLIP reference's CoM, default) or const (lateral position "
                        "and forward speed only: the paper's baseline without SLIP)")
    t.add_argument("--epsilon", type=float, help="bound scale (default: the env's for the bound)")
    t.add_argument("--symmetry", help="none, loss, augment, equivariant or a '+'-combination (default: the preset's; paper none, default equivariant)")
    t.add_argument("--steps", type=int, help="total env steps (default 1000000)")
    t.add_argument("--seed", type=int, help="random seed (default 0)")
    t.add_argument("--seeds", metavar="LIST",
                   help="train several seeds in one process with one batched update (e.g. 0-4 or 0,2,5), seed S in "
                        "OUT/seedS, each folder a single run's; --resume OUT continues the batch")
    t.add_argument("--preset", metavar="|".join(PRESETS),
                   help=f"whole configuration to start from (default {DEFAULT_PRESET}): "
                        + "; ".join(f"{name}: {text}" for name, text in PRESET_HELP.items()))
    t.add_argument("--config", type=Path, metavar="FILE",
                   help="start from a run's config.json (or its folder) instead of a preset: any configuration a "
                        "result folder holds")
    t.add_argument("--out", type=Path, help="new run folder (required for a new run)")
    t.add_argument("--print-config", action="store_true",
                   help="print the resolved configuration, each field with the layer that set it (the preset, the "
                        "gait levers of the card's gait kind, the robot's overrides, given), and exit")
    t.add_argument("--resume", type=Path, metavar="DIR", help="continue the run in DIR from its latest checkpoint")
    t.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="any other SACConfig field, e.g. --set warmup_steps=1000 --set utd_ratio=2")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    t.set_defaults(func=cmd_train)

    e = sub.add_parser("eval", help="evaluate a trained policy (metrics, symmetry error, gait, video)")
    e.add_argument("run", type=Path, help="run folder (its policy.pt or latest checkpoint) or a .pt file")
    e.add_argument("--episodes", type=int, default=5, help="deterministic episodes (default 5)")
    e.add_argument("--video", type=Path, help="write a video of the first episode (.mp4 needs imageio-ffmpeg, else GIF)")
    e.add_argument("--video-episode", default="0", metavar="K|longest",
                   help="which episode the video shows: its index (default 0) or 'longest'")
    e.add_argument("--grf", type=Path, metavar="PNG",
                   help="write a figure of the longest episode's vertical ground reaction force per leg against "
                        "the SLIP reference's per-leg force")
    e.add_argument("--seed", type=int, default=TEST_SEED,
                   help=f"start seeds episode_seed(SEED, k); default {TEST_SEED}: fresh starts, not the periodic "
                        f"evaluation's ({EVAL_SEED}) that decided when training stopped")
    e.add_argument("--robot", help="evaluate on another robot (rejected unless the policy fits it)")
    e.add_argument("--speed", type=float, help="evaluate at another target speed")
    e.add_argument("--simulator", default="pybullet", metavar="|".join(SIMULATORS),
                   help="play the policy in PyBullet (its training simulator, default) or in MuJoCo "
                        "(symslip.envs.mujoco_sim's default settings)")
    e.add_argument("--json", action="store_true", help="machine-readable output")
    e.set_defaults(func=cmd_eval)

    rb = sub.add_parser("robustness", help="policies under pushes, model changes, latency, noise and rough ground")
    rb.add_argument("run", type=Path, nargs="+",
                    help="run folder(s) or .pt file(s); a folder of run folders stands for all of them")
    rb.add_argument("--perturb", action="append", default=[], metavar="NAME=MAG[,MAG...]",
                    help="a perturbation and its magnitudes (repeatable; unperturbed episodes always run first)")
    rb.add_argument("--episodes", type=int, default=20, help="episodes per policy and magnitude (default 20)")
    rb.add_argument("--seed", type=int, default=TEST_SEED, help=f"start seeds episode_seed(SEED, k) (default {TEST_SEED})")
    rb.add_argument("--out", type=Path, default=Path("runs/robustness"), help="folder for the tables and the figure")
    rb.add_argument("--steps", type=int, help="episode length (default: the policy's max_episode_steps)")
    rb.add_argument("--push-step", type=int, default=300, help="control step of a push, plus a random phase of the SLIP cycle")
    rb.add_argument("--push-every", type=float, metavar="S", help="push again every S seconds after the first")
    rb.add_argument("--correlation-length", type=float, default=0.1, help="rough_ground's correlation length [m]")
    rb.set_defaults(func=cmd_robustness)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command == "symmetry" and not (args.robot or args.urdf):
        parser.error("symmetry: give a ROBOT or --urdf PATH")
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError, KeyError) as exc:
        print(f"symslip {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
