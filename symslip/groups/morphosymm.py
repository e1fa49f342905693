"""MorphoSymm interoperability: write a robot's verified group as a MorphoSymm robot config, and
check a MorphoSymm config against the URDF.

MorphoSymm's robot configs (``morpho_symm/cfg/robot/*.yaml``) give, per group generator, the joint
permutation ``permutation_Q_js[k]`` and reflection ``reflection_Q_js[k]`` in the joint order of the
URDF as pinocchio loads it, with generators in the order sagittal, transversal. For the involutive
reflections here the one-line permutation and symslip's ``(g·q)[perm[i]] = sign[i]·q[i]`` coincide
(``perm`` is its own inverse and ``sign[i] == sign[perm[i]]``), so the lists are the same numbers.
"""
from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from symslip.groups.reflections import BASE_REFLECTIONS, candidate_joint_map, _joint_axes
from symslip.groups.symmetry import RobotSymmetry, group_name


def _fmt(v: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:.3g}" for x in np.where(np.abs(v) < 1e-12, 0.0, v)) + "]"


def morphosymm_config(rs: RobotSymmetry) -> dict:
    """The MorphoSymm robot config of ``rs``'s group (generators in symslip's order: sagittal, transversal)."""
    gens = rs.group.generators
    config = {"defaults": ["base_robot"], "name": rs.robot.name,
              "group_label": {1: "C1", 2: "C2", 4: "K4"}[rs.group.order],
              "permutation_Q_js": [r.perm.astype(int).tolist() for r in gens],
              "reflection_Q_js": [r.sign.astype(int).tolist() for r in gens]}
    if rs.robot.feet:
        config["endeff_names"] = list(rs.robot.feet)
    return config


def morphosymm_yaml(rs: RobotSymmetry) -> str:
    """:func:`morphosymm_config` as YAML, with comments naming the joint order and each generator's verdict."""
    config = morphosymm_config(rs)
    head = [f"# MorphoSymm robot config written by `symslip symmetry` from {rs.robot.urdf_path}",
            f"# group {group_name(rs.group)}; joints (q order): " + ", ".join(rs.robot.joint_names)]
    head += [f"# generator {k}: {r.name} reflection, {r.classification} (largest dynamic residual {r.worst})"
             for k, r in enumerate(rs.group.generators)]
    head += [f"# not in the group: {r.name} reflection ({r.classification}: {r.reason})" for r in rs.rejected]
    lines = []
    for key, value in config.items():
        if key in ("permutation_Q_js", "reflection_Q_js"):
            lines.append(f"{key}: [" + ", ".join("[" + ", ".join(map(str, v)) + "]" for v in value) + "]")
        else:
            lines.append(f"{key}: {json.dumps(value)}")  # JSON is YAML flow style
    return "\n".join(head + lines) + "\n"


def read_morphosymm(path: str | Path) -> dict:
    """A MorphoSymm robot config with its ``defaults`` (sibling files, e.g. ``a1.yaml`` for ``go1.yaml``)
    merged in and ``${robot.key}`` references resolved. ValueError naming the file when it is not one."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"MorphoSymm config not found: {path}")
    try:
        config = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"{path} is not YAML: {exc}") from exc
    if not isinstance(config, dict):
        raise ValueError(f"{path} is not a MorphoSymm robot config (not a mapping)")
    merged: dict = {}
    for parent in config.pop("defaults", None) or []:
        name = parent if isinstance(parent, str) else None
        if name and name != "_self_" and (path.parent / f"{name}.yaml").is_file():
            merged.update(read_morphosymm(path.parent / f"{name}.yaml"))
    merged.update(config)
    for key, value in list(merged.items()):
        m = re.fullmatch(r"\$\{robot\.(\w+)\}", str(value))
        if m:
            merged[key] = merged.get(m.group(1))
    if not merged.get("permutation_Q_js") or merged.get("reflection_Q_js") is None:
        raise ValueError(f"{path} is not a MorphoSymm robot config: it has no permutation_Q_js / reflection_Q_js")
    if len(merged["permutation_Q_js"]) != len(merged["reflection_Q_js"]):
        raise ValueError(f"{path}: permutation_Q_js and reflection_Q_js list different numbers of generators")
    return merged


@dataclass
class MorphoSymmCheck:
    """The outcome of :func:`check_morphosymm`: ``agrees`` and one finding per generator."""

    agrees: bool
    findings: list[str] = field(default_factory=list)

    def __str__(self) -> str:
        return "\n".join(self.findings)


def check_morphosymm(rs: RobotSymmetry, config: dict) -> MorphoSymmCheck:
    """Check each generator of a MorphoSymm config against the URDF: it must be the joint map of a base
    reflection (or of their product) that symslip verified; disagreements name the joint and why."""
    robot, model = rs.robot, rs.robot.model
    names, n = robot.joint_names, robot.n_joints
    candidates: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    failures: dict[str, str] = {}
    Rs = dict(BASE_REFLECTIONS, **{"sagittal*transversal": np.prod(list(BASE_REFLECTIONS.values()), axis=0)})
    for name, R in BASE_REFLECTIONS.items():
        try:
            candidates[name] = candidate_joint_map(model, R)
        except ValueError as exc:
            failures[name] = str(exc)
    if len(candidates) == 2:
        (pa, sa), (pb, sb) = candidates.values()
        candidates["sagittal*transversal"] = (pb[pa], sb[pa] * sa)
    verdict = {**{r.name: f"{r.classification}" for r in rs.accepted},
               **{r.name: f"{r.classification} by symslip: {r.reason}" for r in rs.rejected}}
    axes = _joint_axes(model)
    findings, agrees = [], True
    for k, (perm, refl) in enumerate(zip(config["permutation_Q_js"], config["reflection_Q_js"])):
        perm, refl = np.asarray(perm, dtype=int), np.asarray(refl, dtype=float)
        if perm.shape != (n,) or refl.shape != (n,):
            findings.append(f"generator {k}: acts on {len(perm)} joints, the URDF has {n} ({', '.join(names)})")
            agrees = False
            continue
        if not candidates:
            findings.append(f"generator {k}: the URDF has no reflection candidate ({'; '.join(failures.values())})")
            agrees = False
            continue
        diffs = {c: np.flatnonzero((cp != perm) | (cs != refl)) for c, (cp, cs) in candidates.items()}
        best = min(diffs, key=lambda c: len(diffs[c]))
        cp, cs = candidates[best]
        if len(diffs[best]) == 0:
            status = verdict.get(best, "in the group as the product of the two reflections")
            ok = not status.startswith("rejected")
            agrees &= ok
            findings.append(f"generator {k}: agrees with the URDF's {best} reflection ({status})")
            continue
        agrees = False
        lines = [f"generator {k}: closest to the URDF's {best} reflection, but {len(diffs[best])} joint(s) differ"]
        for i in diffs[best][:6]:
            ms = f"{'+' if refl[i] > 0 else '-'}{names[perm[i]] if 0 <= perm[i] < n else perm[i]}"
            ss = f"{'+' if cs[i] > 0 else '-'}{names[cp[i]]}"
            if cp[i] != perm[i]:
                why = f"{names[cp[i]]} is the joint at the mirrored placement"
            else:
                a, revolute = axes[i + 2]
                R = Rs[best]
                image = (np.linalg.det(R) if revolute else 1.0) * (R @ a)
                why = (f"the {best} reflection maps {names[i]}'s axis {_fmt(a)} to {_fmt(image)}"
                       f"{' (a revolute axis is a pseudo-vector)' if revolute else ''}, and "
                       f"{names[cp[i]]}'s axis is {_fmt(axes[cp[i] + 2][0])}")
            lines.append(f"  joint {names[i]!r}: MorphoSymm maps it to {ms}, the URDF to {ss} ({why})")
        if "q_zero" in config and config["q_zero"] is not None:
            lines.append("  (the config sets a q_zero offset, which symslip's joint maps do not use)")
        findings.append("\n".join(lines))
    return MorphoSymmCheck(agrees, findings)
