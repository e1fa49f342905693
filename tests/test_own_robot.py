"""A robot of one's own: the tutorial's commands (docs/own_robot.md) on a short budget, every card's
mirrored MDP under the default preset's levers and its equivariant actor, bad URDFs and cards named
in one line."""
import contextlib
import dataclasses
import io
import re
import shlex
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from symslip.cli import main as cli
from symslip.robots import RobotError, example_robot_data_dir, known_robots, load_robot, robot_from_card
from symslip.robots.card import FROUDE
from symslip.sac import preset_config
from symslip.sac.symmetry import make_networks, symmetry_error
from symslip.sac.trainer import make_config_env
from test_envs import rollout

ERD = example_robot_data_dir()
ROOT = Path(__file__).resolve().parents[1]
CARDS = ROOT / "symslip/robots/cards"
WRITTEN = {"go1": "go1_description/urdf/go1.urdf", "a1": "a1_description/urdf/a1.urdf",
           "go2": "go2_description/urdf/go2.urdf"}  # the shipped cards `symslip card` wrote
BUDGET = {"train": ["--steps", "1200", "--set", "warmup_steps=800", "--set", "n_envs=2", "--set", "threads=1",
                    "--set", "batch_size=64", "--set", "eval_interval=0", "--no-progress"],
          "eval": ["--episodes", "1"]}
MIRROR_STEPS = 120


def run(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = cli(argv)
    return rc, out.getvalue(), err.getvalue()


def one_line_error(argv: list[str], *words: str) -> str:
    rc, _, err = run(argv)
    assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    assert all(w in err for w in words), (words, err)
    return err


def tutorial() -> tuple[str, list[str]]:
    """The tutorial's URDF expression and its `symslip` command lines."""
    block = (ROOT / "docs/own_robot.md").read_text().split("```bash\n", 1)[1].split("```", 1)[0]
    first, *lines = block.strip().splitlines()
    code = re.fullmatch(r'URDF=\$\(python -c "(.*)"\)', first).group(1)
    return code, lines


def test_tutorial_runs_from_a_urdf_to_an_evaluated_policy(tmp_path, monkeypatch):
    """The page's commands in order: the card is the shipped go1 card, it checks, the group and SLIP
    gait print, training starts and writes a policy, its evaluation reports an equivariant policy and a video."""
    code, lines = tutorial()
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        exec(code, {})
    urdf = printed.getvalue().strip()
    assert Path(urdf) == ERD / WRITTEN["go1"]
    monkeypatch.chdir(tmp_path)
    outputs = []
    for line in lines:
        argv = shlex.split(line.replace("$URDF", urdf))
        assert argv[0] == "symslip", line
        rc, out, err = run(argv[1:] + BUDGET.get(argv[1], []))
        assert rc == 0, (line, err)
        outputs.append(out)
    card, check, symmetry, slip, train, evaluation = outputs
    assert (tmp_path / "go1.yaml").read_text() == (CARDS / "go1.yaml").read_text()
    assert "no problems" in check and "group C2" in check
    assert "symmetry group C2" in symmetry and "FL_hip_joint -> -FR_hip_joint" in symmetry
    assert "worst_force_ratio" in slip and (tmp_path / "go1_slip.png").stat().st_size > 0
    assert "trained 1200 steps" in train and (tmp_path / "runs/go1/policy.pt").is_file()
    error = float(re.search(r"symmetry error\s+(\S+)", evaluation).group(1))
    video = Path(re.search(r"video\s+(\S+)", evaluation).group(1))
    assert error <= 1e-5 and (tmp_path / video).stat().st_size > 0 and "gait" in evaluation


@pytest.mark.parametrize("name", sorted(WRITTEN))
def test_shipped_cards_are_what_symslip_card_writes_and_pass_the_check(name, tmp_path):
    out = tmp_path / f"{name}.yaml"
    assert run(["card", str(ERD / WRITTEN[name]), "--out", str(out)])[0] == 0
    assert out.read_text() == (CARDS / f"{name}.yaml").read_text()
    rc, text, _ = run(["card", "--check", str(out)])
    assert rc == 0 and "no problems" in text, text
    robot = load_robot(out)
    fr = [v ** 2 / (9.81 * robot.r0) for v in robot.speeds]
    assert robot.speeds and fr == pytest.approx(FROUDE[2], abs=0.01)  # Solo's Froude numbers, rounded speeds
    assert robot.alternating_stances == ((robot.feet[0], robot.feet[3]), (robot.feet[1], robot.feet[2]))


def chained(env, actions: np.ndarray, **reset_kw) -> dict:
    """Episodes from seeds 11, 12, ... one after another until ``len(actions)`` steps are taken."""
    parts, t, seed = [], 0, 11
    while t < len(actions):
        part = rollout(env, actions[t:], seed=seed, **reset_kw)
        parts.append(part)
        t, seed = t + len(part["rew"]), seed + 1
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


@pytest.mark.parametrize("name", known_robots())
def test_every_card_mirrors_its_mdp_with_the_default_levers_and_its_actor_is_equivariant(name):
    """With the default preset's levers (the gait clock, the stance bound, ... its gait kind has), a
    mirrored start and mirrored actions give the mirrored rollout over 120 steps of consecutive
    episodes, for every group element; an equivariant actor keeps its symmetry error <= 1e-5 on
    the states visited. The simulation carries the URDF's whole mass (no link given PyBullet's 1 kg)."""
    assert_mirrored_mdp(name)


CARDED = ("a1_description/urdf/a1.urdf", "anymal_b_simple_description/robots/anymal-kinova.urdf",
          "anymal_b_simple_description/robots/anymal.urdf", "anymal_c_simple_description/urdf/anymal.urdf",
          "b1_description/urdf/b1-z1.urdf", "b1_description/urdf/b1.urdf", "bolt_description/robots/bolt.urdf",
          "go1_description/urdf/go1.urdf", "go2_description/urdf/go2.urdf", "hyq_description/robots/hyq_no_sensors.urdf",
          "laikago_description/urdf/laikago.urdf", "solo_description/robots/solo.urdf",
          "solo_description/robots/solo12.urdf")
"""The example-robot-data URDFs `symslip card` writes a card for (the others: a one-line error, tested below)."""


@pytest.mark.parametrize("urdf", CARDED)
def test_cards_symslip_card_writes_mirror_their_mdp_with_the_default_levers(urdf, tmp_path):
    """Every card `symslip card` writes passes the same mirror test, given by path (the default
    preset's levers by its gait kind)."""
    card = tmp_path / "robot.yaml"
    assert run(["card", str(ERD / urdf), "--out", str(card)])[0] == 0
    assert_mirrored_mdp(str(card))


def assert_mirrored_mdp(name: str) -> None:
    """The mirror test of a card (by name or path): see the test above."""
    robot = load_robot(name)
    config = preset_config("default", robot=name, bound="slip")
    speed = robot.speeds[-1]
    make = lambda v: make_config_env(dataclasses.replace(config, speed=v, epsilon=10.0))  # noqa: E731
    base = make(speed)
    sim, sym = base.unwrapped.sim, base.unwrapped.symmetry
    masses = [sim.client.getDynamicsInfo(sim.body, j)[0] for j in range(-1, sim.client.getNumJoints(sim.body))]
    assert sum(masses) == pytest.approx(robot.mass, rel=1e-9) and masses[0] > 0
    actions = np.random.default_rng(0).uniform(-0.3, 0.3, (MIRROR_STEPS, base.action_space.shape[0]))
    ref = chained(base, actions)
    for k, g in enumerate(sym.elements):
        mirrored = make(-speed if sym.flips_forward(g) else speed)
        mir = chained(mirrored, np.array([sym.mirror_action(a, g) for a in actions]), options={"mirror": g})
        assert len(mir["obs"]) == len(ref["obs"]) and np.array_equal(mir["term"], ref["term"])
        err = np.abs(mir["obs"] - sym.mirror_obs(ref["obs"], g)).max()
        assert err < 1e-5, f"{sym.element_names[k]}: observation mirror error {err}"
        assert np.allclose(mir["rew"], ref["rew"], rtol=0, atol=1e-9)
        if k > 0:
            assert np.abs(mir["obs"] - ref["obs"]).max() > 1e-2
        mirrored.close()
    base.close()
    torch.manual_seed(0)
    actor = make_networks(sym, True, (64, 64))[0]
    assert symmetry_error(actor, sym, torch.as_tensor(ref["obs"], dtype=torch.float32)) <= 1e-5


CARD_OR_UNSUPPORTED = ("has no floating base", "closed kinematic loop", "is continuous", "leg end(s)",
                       "joints about the lateral axis", "no position limit", "defines no <link>",
                       "no posture within the URDF's joint limits")


def test_every_example_robot_data_urdf_gives_a_card_or_names_what_is_unsupported():
    cards = set()
    for path in sorted(ERD.rglob("*.urdf")):
        rel = str(path.relative_to(ERD))
        rc, out, err = run(["card", str(path)])
        if rc == 0:
            robot = robot_from_card(yaml.safe_load(out))
            assert robot.pd is not None and robot.alternating_stances is not None, rel
            cards.add(rel)
        else:
            assert rc == 2 and err.count("\n") == 1 and str(path) in err, (rel, err)
            assert any(w in err for w in CARD_OR_UNSUPPORTED), (rel, err)
    assert cards == set(CARDED)


def test_a_urdf_whose_meshes_are_missing_gives_a_card_and_simulates(tmp_path):
    """Go1 moved away from its meshes (relative paths to nowhere): the card names the URDF relative
    to itself, the simulated copy drops the visuals and keeps the physics (the base box from the
    trunk's collision box, the whole mass)."""
    text = re.sub(r"package://(example-robot-data/robots/)?go1_description/", "../nowhere/",
                  (ERD / WRITTEN["go1"]).read_text())
    (tmp_path / "robot.urdf").write_text(text)
    assert run(["card", str(tmp_path / "robot.urdf"), "--out", str(tmp_path / "mine.yaml")])[0] == 0
    assert yaml.safe_load((tmp_path / "mine.yaml").read_text())["urdf"] == "robot.urdf"
    env = make_config_env(preset_config("default", robot=str(tmp_path / "mine.yaml"), bound="slip", speed=1.1))
    env.reset(seed=0)
    sim = env.unwrapped.sim
    simulated = sim.urdf.read_text()
    assert "nowhere" not in simulated and len(re.findall(r"<collision>\s*<origin[^>]*/>\s*<geometry>\s*<sphere",
                                                         simulated)) == simulated.count("<collision") == 8 + 4
    mass = sum(sim.client.getDynamicsInfo(sim.body, j)[0] for j in range(-1, sim.client.getNumJoints(sim.body)))
    assert mass == pytest.approx(load_robot("go1").mass, rel=1e-9)
    env.close()


def _card(tmp_path: Path, name: str, **change) -> Path:
    card = yaml.safe_load((CARDS / "go1.yaml").read_text())
    card["urdf"] = str(ERD / WRITTEN["go1"])
    for key, value in change.items():
        if value is None:
            card.pop(key)
        else:
            card[key] = value
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(card))
    return path


def test_bad_cards_and_urdfs_are_one_line_errors_naming_the_field(tmp_path):
    go1 = yaml.safe_load((CARDS / "go1.yaml").read_text())
    posture = {j: a for j, a in go1["nominal_posture"].items() if j != "RR_calf_joint"}
    bad = {"feet": (_card(tmp_path, "feet", feet=["FL_foot", "FR_foot", "RL_foot", "RR_toe"]), "'RR_toe'"),
           "r0": (_card(tmp_path, "r0", r0=-0.3), "-0.3"),
           "nominal_posture": (_card(tmp_path, "posture", nominal_posture=posture), "RR_calf_joint"),
           "urdf": (_card(tmp_path, "urdf", urdf="no/such/robot.urdf"), "no/such/robot.urdf"),
           "joint, not a link": (_card(tmp_path, "joint", feet=["FL_foot", "FR_foot", "RL_foot", "RR_calf_joint"]),
                                 "feet")}
    for field, (path, detail) in bad.items():
        for argv in (["card", "--check", str(path)], ["slip", str(path), "--speed", "1.0"]):
            one_line_error(argv, field, detail)
    one_line_error(["card", str(tmp_path / "none.urdf")], "URDF not found", "none.urdf")
    text = (ERD / WRITTEN["go1"]).read_text()
    loop = tmp_path / "loop.urdf"  # the calf also hangs from the hip: a closed chain
    loop.write_text(text.replace("</robot>", '<joint name="extra" type="fixed"><parent link="FL_hip"/>'
                                             '<child link="FL_calf"/></joint></robot>'))
    one_line_error(["card", str(loop)], "closed kinematic loop", "'FL_calf'", "'extra'")
    with pytest.raises(RobotError, match="nominal_posture"):
        load_robot(bad["nominal_posture"][0])


def test_check_names_each_problem_and_fails(tmp_path):
    go1 = yaml.safe_load((CARDS / "go1.yaml").read_text())
    torque = {**go1["limits"]["torque"], "FL_calf_joint": 50.0}
    path = _card(tmp_path, "strong", limits={**go1["limits"], "torque": torque}, pd=None, r0=0.25)
    rc, out, _ = run(["card", "--check", str(path)])
    problems = [line for line in out.splitlines() if line.startswith("  problem: ")]
    assert rc == 1 and f"{len(problems)} problem(s)" in out, out
    for words in (("exceeds the URDF's effort limit", "'FL_calf_joint'", "35.55"), ("limits.torque", "sagittal", "'FR_calf_joint'"),
                  ("pd:", "no PD gains"), ("r0/nominal_posture", "in the ground")):
        assert sum(all(w in p for w in words) for p in problems) == 1, (words, problems)
