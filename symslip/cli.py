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
    rs = analyse_robot(robot, tol=args.tol)
    return {
        "robot": robot.name,
        "urdf": str(robot.urdf_path),
        "group": group_name(rs.group),
        "order": rs.group.order,
        "elements": list(rs.group.names),
        "joint_names": list(robot.joint_names),
        "feet": list(robot.feet),
        "tolerance": args.tol,
        "generators": {r.name: {"perm": r.perm.tolist(), "sign": r.sign.astype(int).tolist(),
                                "feet_perm": r.feet_perm.tolist(), "residual": r.residual,
                                "residuals": r.residuals} for r in rs.accepted},
        "rejected": {r.name: {"reason": r.reason, "residual": r.residual, "residuals": r.residuals}
                     for r in rs.rejected},
        "observation": rs.locomotion_layout().describe(),
    }


def _print_symmetry(rep: dict) -> None:
    print(f"{rep['robot']}: symmetry group {rep['group']} (order {rep['order']}), URDF {rep['urdf']}")
    names = rep["joint_names"]
    for name, gen in rep["generators"].items():
        print(f"\n  {name} reflection (verified, max relative residual {gen['residual']:.2e})")
        for i, j in enumerate(names):
            s = "+" if gen["sign"][i] > 0 else "-"
            print(f"    {j:>10} -> {s}{names[gen['perm'][i]]}")
        if rep["feet"]:
            print("    feet: " + ", ".join(f"{f}->{rep['feet'][gen['feet_perm'][i]]}" for i, f in enumerate(rep["feet"])))
    for name, rej in rep["rejected"].items():
        print(f"\n  {name} reflection rejected: {rej['reason']}")
    if not rep["generators"]:
        print("\n  no reflection symmetry verified: the group is trivial")
    print("\n  observation layout: " + ", ".join(f"{f['field']}[{f['slice'][0]}:{f['slice'][1]}]:{f['rep']}"
                                               for f in rep["observation"]))


def cmd_symmetry(args) -> int:
    rep = _symmetry_report(args)
    if args.json:
        print(json.dumps(rep, indent=2))
    else:
        _print_symmetry(rep)
    return 0


def cmd_demo(args) -> int:
    """The main job: both robots' derived symmetry."""
    for robot in ("bolt", "solo"):
        _print_symmetry(_symmetry_report(argparse.Namespace(robot=robot, urdf=None, tol=1e-3)))
        print()
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="symslip", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("symmetry", help="derive and verify a robot's reflection symmetry group")
    s.add_argument("robot", nargs="?", help="robot card name or card path (e.g. bolt, solo)")
    s.add_argument("--urdf", type=Path, help="analyse any floating-base URDF instead of a card")
    s.add_argument("--tol", type=float, default=1e-3, help="acceptance tolerance on relative residuals")
    s.add_argument("--json", action="store_true", help="machine-readable output")
    s.set_defaults(func=cmd_symmetry)

    d = sub.add_parser("demo", help="the README's main job")
    d.add_argument("--out", type=Path, default=Path("runs/demo"), help="output folder")
    d.set_defaults(func=cmd_demo)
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
