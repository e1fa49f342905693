"""Markdown tables of compare.py's rows: per policy group and simulator setting, episodes inside the
SLIP bound to the time limit, episodes without a fall (bounds off), mean forward speed, gait classes,
and the starts whose outcome (inside the bound to the end or not) is PyBullet's.

    .venv/bin/python experiments/results/mujoco/table.py experiments/results/mujoco/comparison.json
"""
from __future__ import annotations

import json
import sys
from collections import Counter

GROUPS = {"bolt_1.05_default": "Bolt 1.05, default preset",
          "solo_0.96_default": "Solo 0.96, default preset",
          "time_to_run_bolt_1.05": "Bolt 1.05, default preset (committed)",
          "gait_swing05_clearstart": "Bolt 1.05, default task (committed)",
          "time_to_run_solo_0.96": "Solo 0.96, default preset (committed)",
          "solo_0.96_leg0": "Solo 0.96, default preset (committed)",
          "gait_sbound": "Solo 0.96, default task (committed)"}


def group(policy: str) -> str:
    return next(key for key in GROUPS if key in policy)


def seed(policy: str) -> str:
    return next(part[len("seed"):] for part in policy.split("/") if part.startswith("seed"))


def main(path: str) -> None:
    rows = json.load(open(path))["rows"]
    reference = {r["policy"]: r for r in rows if r["simulator"] == "pybullet"}
    settings = list(dict.fromkeys(r["simulator"] for r in rows))
    print("| policies | simulator | inside bound to 1 000 | no fall (bounds off) | same outcome as PyBullet "
          "| forward speed [m/s] | gait classes |")
    print("|---|---|---|---|---|---|---|")
    rows = [r for r in rows if r["policy"] in reference]
    for key, name in GROUPS.items():
        seeds = " ".join(sorted({seed(r["policy"]) for r in rows if group(r["policy"]) == key}))
        label = f"{name}, seed{'s' if len(seeds) > 1 else ''} {seeds}"
        for s in settings:
            sel = [r for r in rows if r["simulator"] == s and group(r["policy"]) == key]
            if not sel:
                continue
            n = sum(r["episodes"] for r in sel)
            inside = sum(r["inside_bound_1000"] for r in sel)
            fall = sum(r.get("no_fall_1000", 0) for r in sel)
            same = sum((a >= 1000) == (b >= 1000) for r in sel
                       for a, b in zip(r["episode_lengths"], reference[r["policy"]]["episode_lengths"]))
            speed = sum(r["forward_speed"] for r in sel) / len(sel)
            gaits = Counter()
            for r in sel:
                gaits.update(r["gait_classes"])
            classes = ", ".join(f"{g} {k}" for g, k in gaits.most_common()) or "—"
            print(f"| {label} | {s} | {inside} / {n} | {fall} / {n} | {same} / {n} | {speed:.3f} | {classes} |")


if __name__ == "__main__":
    main(sys.argv[1])
