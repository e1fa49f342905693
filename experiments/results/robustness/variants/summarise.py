"""Merge the variants' `symslip robustness` tables with the default preset's (SLIP, equivariant) at the same
points: summary.json (the rows :mod:`symslip.analysis.claims` reads), summary.md and survival_<robot>.png.

    .venv/bin/python experiments/results/robustness/variants/summarise.py
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from symslip.analysis.claims import lasts, symmetry_more_robust, without_slip_as_robust

HERE = Path(__file__).resolve().parent
ROBOTS = {"bolt_1.05": ("bolt", 1.05, "Bolt 1.05 m/s"), "solo_0.96": ("solo", 0.96, "Solo 0.96 m/s")}
VARIANTS = [("slip", "equivariant"), ("slip", "loss+augment"), ("slip", "none"),
            ("const", "equivariant"), ("const", "loss+augment"), ("const", "none")]
DEFAULT = ("slip", "equivariant")
"""The default preset's policies, measured in ../<robot>/ and ../<robot>_sweep/."""


def _folder(variant: tuple[str, str]) -> str:
    return f"{variant[0]}_{variant[1].replace('+', '-')}"


def _label(variant: tuple[str, str]) -> str:
    return f"{'SLIP' if variant[0] == 'slip' else 'constant'} {variant[1]}"


def _tables(robot: str, variant: tuple[str, str]) -> list[dict]:
    """The `symslip robustness` rows of one robot's variant, from its first pass and its sweep (whose
    unperturbed rows, the same episodes, are dropped)."""
    first, sweep = ((HERE.parent / robot, HERE.parent / f"{robot}_sweep") if variant == DEFAULT else
                    (HERE / robot / _folder(variant), HERE / robot / f"{_folder(variant)}_sweep"))
    if not (first / "robustness.json").is_file():
        return []
    rows = json.loads((first / "robustness.json").read_text())["rows"]
    if (sweep / "robustness.json").is_file():
        rows += [r for r in json.loads((sweep / "robustness.json").read_text())["rows"] if r["perturbation"] != "none"]
    return rows


def _slip_bound_steps(robot: str) -> dict:
    """policy label → unperturbed episodes' steps inside the SLIP bound, for the constant-bound policies
    (slip_bound.json, from slip_bound.py)."""
    path = HERE / robot / "slip_bound.json"
    return json.loads(path.read_text()) if path.is_file() else {}


def _inside_steps(e: dict) -> int:
    """Steps an episode spent inside the bound it was checked against: up to leaving it or the end."""
    return e["left_bound_at"] if e["left_bound_at"] is not None else e["length"]


def summary_rows(robot: str, points: set) -> list[dict]:
    """One row per policy and point (the unperturbed one and ``points``), with ``kept``: the starts that
    policy survived both unperturbed and perturbed."""
    name, speed, _ = ROBOTS[robot]
    slip_bound = _slip_bound_steps(robot)
    out = []
    for variant in VARIANTS:
        tables = _tables(robot, variant)
        for policy in dict.fromkeys(r["policy"] for r in tables):
            mine = {(r["perturbation"], float(r["magnitude"])): r for r in tables if r["policy"] == policy}
            nominal = {e["seed"]: e["survived"] for e in mine[("none", 0.0)]["per_episode"]}
            seed = int(policy.rsplit("seed", 1)[1])
            for point in [("none", 0.0), *sorted(points)]:
                if point not in mine:
                    continue
                eps = mine[point]["per_episode"]
                row = {"robot": name, "speed": speed, "bound": variant[0], "symmetry": variant[1], "seed": seed,
                       "policy": policy, "perturbation": point[0], "magnitude": point[1], "episodes": len(eps),
                       "survived": sum(e["survived"] for e in eps),
                       "kept": sum(e["survived"] and nominal[e["seed"]] for e in eps),
                       "speed_error": mine[point]["speed_error"]}
                if point == ("none", 0.0):
                    if variant[0] == "slip":
                        steps = [_inside_steps(e) for e in eps]
                    else:
                        steps = slip_bound.get(policy)
                    row["steps_inside_slip_bound"] = None if steps is None else float(np.mean(steps))
                    row["lasted_inside_slip_bound"] = None if steps is None else sum(
                        s >= e["length"] and e["survived"] for s, e in zip(steps, eps))
                out.append(row)
    return out


def _points_of(robot: str) -> set:
    """The perturbed points every non-default variant was measured at."""
    sets = [{(r["perturbation"], float(r["magnitude"])) for r in _tables(robot, v)} - {("none", 0.0)}
            for v in VARIANTS if v != DEFAULT and _tables(robot, v)]
    return set.intersection(*sets) if sets else set()


def _point_label(point: tuple) -> str:
    return "none" if point[0] == "none" else f"{point[0]} {point[1]:+g}"


def table(rows: list[dict], points: list) -> list[str]:
    head = ["variant", "policies lasting / all"] + [_point_label(p) for p in points] + \
        ["kept by lasting policies", "unperturbed: mean steps inside the SLIP bound", "lasted inside it"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for variant in VARIANTS:
        mine = [r for r in rows if (r["bound"], r["symmetry"]) == variant]
        if not mine:
            continue
        nominal = [r for r in mine if r["perturbation"] == "none"]
        lasting = {r["seed"] for r in nominal if lasts(r)}
        cells = []
        for p in points:
            sel = [r for r in mine if (r["perturbation"], r["magnitude"]) == p]
            cells.append(f"{sum(r['survived'] for r in sel)}/{sum(r['episodes'] for r in sel)}")
        perturbed = [r for r in mine if r["perturbation"] != "none" and r["seed"] in lasting]
        base = sum(r["survived"] for r in nominal if r["seed"] in lasting) * (len(points) - 1)
        kept = f"{sum(r['kept'] for r in perturbed) / base:.0%}" if base else "–"
        steps = [r["steps_inside_slip_bound"] for r in nominal if r.get("steps_inside_slip_bound") is not None]
        lasted = [r["lasted_inside_slip_bound"] for r in nominal if r.get("lasted_inside_slip_bound") is not None]
        out.append(f"| {_label(variant)} | {len(lasting)}/{len(nominal)} | " + " | ".join(cells) + f" | {kept} | "
                   + (f"{np.mean(steps):.0f}" if steps else "–") + " | "
                   + (f"{sum(lasted)}/{sum(r['episodes'] for r in nominal)}" if lasted else "–") + " |")
    return out


def plot(rows: list[dict], points: list, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.0, 3.4))
    width = 0.8 / len(VARIANTS)
    for i, variant in enumerate(VARIANTS):
        share = []
        for p in points:
            sel = [r for r in rows
                   if (r["bound"], r["symmetry"]) == variant and (r["perturbation"], r["magnitude"]) == p]
            share.append(sum(r["survived"] for r in sel) / sum(r["episodes"] for r in sel) if sel else np.nan)
        ax.bar(np.arange(len(points)) + (i - (len(VARIANTS) - 1) / 2) * width, share, width, label=_label(variant),
               color=f"C{i % 3}", hatch="" if variant[0] == "slip" else "//", edgecolor="white")
    ax.set(xticks=range(len(points)), xticklabels=[_point_label(p).replace(" ", "\n") for p in points],
           ylim=(0, 1.02), ylabel="episodes without a fall")
    ax.set_title(title, fontsize=9)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=7, ncol=3, loc="upper center", bbox_to_anchor=(0.5, -0.2), frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=80, bbox_inches="tight")
    plt.close(fig)


def main() -> None:
    rows, lines = [], ["# Robustness of the six variants (generated by summarise.py)", ""]
    for robot, (_, _, title) in ROBOTS.items():
        pts = _points_of(robot)
        mine = summary_rows(robot, pts)
        rows += mine
        points = [("none", 0.0), *sorted(pts)]
        n = {r["episodes"] for r in mine}
        plot(mine, points, HERE / f"survival_{robot}.png",
             f"{title}: survival per variant, {min(n)} episodes per policy and point")
        lines += [f"## {title}", "", "Episodes without a fall, pooled over the variant's policies.", ""] + \
            table(mine, points) + [""]
    summary = {"rows": rows}
    (HERE / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    cells = [{"robot": r, "speed": s, "bound": "slip", "symmetry": "none"} for r, s, _ in ROBOTS.values()]
    lines += ["## The claims", ""]
    for claim in (symmetry_more_robust, without_slip_as_robust):
        c = claim(cells, summary)
        lines += [f"- **{c['claim']}: {c['verdict']}.** {c['evidence']}"]
    (HERE / "summary.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
