"""Domain randomisation: each term changes what it says, draws are seeded, the randomised MDP stays
mirror-symmetric, bad values are one-line errors naming the field."""
import dataclasses

import numpy as np
import pytest
from test_envs import SPEEDS, rollout

from symslip.envs import EnvConfig, make_env
from symslip.envs.terms.terminations import fallen
from symslip.sac import make_config_env, preset_config

ALL = {"randomise_payload": 0.3, "randomise_friction": (0.3, 1.2), "randomise_strength": 0.5,
       "randomise_latency": 2, "randomise_push": 0.5, "randomise_push_interval_s": 0.05,
       "randomise_push_grace_s": 0.02, "randomise_push_widen": 3.0, "randomise_push_rephase": True}
"""Every randomisation, with pushes every 10 control steps so that a short rollout meets several."""


def _seed_where(make, name: str, attribute: str, accept) -> int:
    """The first reset seed whose draw of randomiser ``name``'s ``attribute`` passes ``accept``."""
    env = make()
    for seed in range(100):
        env.reset(seed=seed)
        if accept(getattr(env.unwrapped.randomisers[name], attribute)):
            env.close()
            return seed
    raise AssertionError(f"none of 100 seeds drew {name}.{attribute} as asked")


@pytest.mark.parametrize("robot", ["bolt", "solo"])
def test_mdp_with_every_randomisation_is_symmetric(robot):
    """The mirrored env with the mirrored draw gives the mirrored rollout (tolerances of test_mdp_is_symmetric),
    the pitch bound on too."""
    speed, steps = SPEEDS[robot], 45
    levers = {"action": "pd", "start": "flight", "epsilon": 10.0, "pitch_bound": 0.5, **ALL}
    base = make_env(robot, speed=speed, **levers)
    sym = base.unwrapped.symmetry
    actions = np.random.default_rng(0).uniform(-0.6, 0.6, (steps, base.action_space.shape[0]))
    ref = rollout(base, actions, seed=4)
    assert len(ref["rew"]) == steps, "the reference rollout should not terminate"
    drawn = base.unwrapped.randomisers
    assert drawn["randomise_latency"].steps > 0 and abs(drawn["randomise_payload"].load) > 0
    assert len([t for t in drawn["randomise_push"].pushes if t < steps]) >= 3
    for k, g in enumerate(sym.elements):
        mirrored = make_env(robot, speed=-speed if sym.flips_forward(g) else speed, **levers)
        mir = rollout(mirrored, [sym.mirror_action(a, g) for a in actions], seed=4, options={"mirror": g})
        R = mirrored.unwrapped.group.base_matrix(mirrored.unwrapped.group.index(g))
        pushes = mirrored.unwrapped.randomisers["randomise_push"].pushes
        assert pushes.keys() == drawn["randomise_push"].pushes.keys()
        assert all(np.allclose(pushes[t], R @ dv, rtol=0, atol=1e-15) for t, dv in drawn["randomise_push"].pushes.items())
        err = np.abs(mir["obs"] - sym.mirror_obs(ref["obs"], g)).max()
        assert err < 1e-5, f"{sym.element_names[k]}: observation mirror error {err}"
        assert np.allclose(mir["rew"], ref["rew"], rtol=0, atol=1e-9)
        assert np.array_equal(mir["term"], ref["term"])
        if k > 0:
            assert np.abs(mir["obs"] - ref["obs"]).max() > 1e-2
        mirrored.close()
    base.close()


def test_payload_is_a_drawn_share_of_the_robot_mass_at_the_base():
    env = make_env("bolt", randomise_payload=0.2)
    sim, total = env.unwrapped.sim, float(sum(i.mass for i in env.unwrapped.model.inertias))
    inertia = sim.client.getDynamicsInfo(sim.body, -1)[2]
    loads = []
    for seed in range(6):
        env.reset(seed=seed)
        mass, _, after = sim.client.getDynamicsInfo(sim.body, -1)[:3]
        load = env.unwrapped.randomisers["randomise_payload"].load
        assert mass == pytest.approx(sim.base_mass + load, abs=1e-12) and abs(load) <= 0.2 * total
        assert after == pytest.approx(inertia, rel=1e-12)  # a point load at the CoM
        loads.append(load)
    assert len(set(loads)) == 6 and min(loads) < 0 < max(loads)
    env.close()


def test_friction_is_one_drawn_coefficient_of_the_ground():
    env = make_env("bolt", randomise_friction=(0.4, 0.9))
    sim, seen = env.unwrapped.sim, []
    for seed in range(5):
        env.reset(seed=seed)
        mu = sim.client.getDynamicsInfo(sim.plane, -1)[1]
        assert mu == env.unwrapped.randomisers["randomise_friction"].friction and 0.4 <= mu <= 0.9
        seen.append(mu)
    assert len(set(seen)) == 5
    env.close()


def test_applied_torque_is_capped_at_the_scaled_limit():
    make = lambda: make_env("bolt", epsilon=20.0, randomise_strength=0.4)  # noqa: E731
    seed = _seed_where(make, "randomise_strength", "scale", lambda s: s < 0.8)
    env = make()
    env.reset(seed=seed)
    s, limit = env.unwrapped.randomisers["randomise_strength"].scale, env.unwrapped.robot.limits.torque
    a = np.array([1.0, -1.0, 0.5, -0.2, 1.0, -1.0])
    torque = env.step(a)[4]["torque"]
    assert np.array_equal(torque, np.clip(a * limit, -s * limit, s * limit)) and np.abs(torque / limit).max() == s
    env.close()
    pd = make_env("bolt", epsilon=20.0, action="pd", randomise_strength=0.4)
    pd.reset(seed=seed)
    peaks = [np.abs(pd.step(np.full(6, (-1.0) ** t))[4]["torque"] / limit).max() for t in range(10)]
    assert max(peaks) == pytest.approx(s, abs=1e-12)  # the PD law saturates at the scaled limit
    pd.close()


def test_latency_applies_each_action_the_drawn_steps_late():
    make = lambda: make_env("bolt", epsilon=20.0, randomise_latency=3)  # noqa: E731
    seed = _seed_where(make, "randomise_latency", "steps", lambda k: k == 2)
    env = make()
    env.reset(seed=seed)
    limit = env.unwrapped.robot.limits.torque
    given = np.random.default_rng(0).uniform(-1, 1, (6, 6))
    applied = [env.step(a)[4]["torque"] for a in given]
    assert not np.any(applied[:2])
    assert all(np.array_equal(t, a * limit) for t, a in zip(applied[2:], given[:4]))
    env.close()


def test_push_changes_the_base_velocity_by_the_drawn_change_and_its_grace_keeps_the_episode():
    flat = {"randomise_push": 2.0, "randomise_push_interval_s": 0.2}
    seed = _seed_where(lambda: make_env("bolt", **flat), "randomise_push", "pushes",
                       lambda p: 5 <= min(p) < 10 and abs(p[min(p)][0]) > 1.0)
    runs = {}
    for name, fields in (("nominal", {}), ("pushed", flat), ("grace", {**flat, "randomise_push_grace_s": 0.05})):
        env = make_env("bolt", **fields)
        env.reset(seed=seed)
        out = [env.step(np.zeros(6)) for _ in range(20)]
        runs[name] = ([o[4]["com_state"] for o in out], [o[2] for o in out], env.unwrapped.randomisers)
        env.close()
    first = min(runs["pushed"][2]["randomise_push"].pushes)
    dv = runs["pushed"][2]["randomise_push"].pushes[first]
    (a, end_a, _), (b, end_b, _), (_, end_c, _) = runs["nominal"], runs["pushed"], runs["grace"]
    assert all(np.array_equal(x, y) for x, y in zip(a[:first], b[:first]))  # nothing changes before it
    assert b[first][3:5] - a[first][3:5] == pytest.approx(dv[:2], abs=0.03)  # one control step after it
    assert not any(end_a) and end_b[first]  # forward by more than the bound's ẋ half-width: out
    assert not any(end_c[first:first + 10])  # 50 ms of grace: not checked


def test_a_widening_grace_checks_the_bound_at_widths_narrowing_from_k_times_back_to_its_own():
    flat = {"randomise_push": 2.0, "randomise_push_interval_s": 0.2, "randomise_push_grace_s": 0.05}
    seed = _seed_where(lambda: make_env("bolt", **flat), "randomise_push", "pushes",
                       lambda p: 5 <= min(p) < 10 and abs(p[min(p)][0]) > 1.0)
    ends = {}
    for k in (0.0, 1.5, 20.0):
        env = make_env("bolt", **flat, randomise_push_widen=k)
        env.reset(seed=seed)
        push = env.unwrapped.randomisers["randomise_push"]
        first = min(push.pushes)
        ends[k] = [env.step(np.zeros(6))[2] for _ in range(first + 1)][-1]
        # the grace is 0.05 s, 10 control steps at 200 Hz: k at the push, half-way back at 5, its own at 10
        assert [push.widening(first + d) for d in (0, 5, 10)] == pytest.approx(
            [1.0, 1.0, 1.0] if k == 0 else [k, 1 + (k - 1) / 2, 1.0])
        assert push.widening(first - 1) == 1.0 and push.excused(first) == (k == 0)
        env.close()
    # the push of > 1 m/s along x: unchecked (0), out at 1.5× the ẋ half-width, inside at 20×
    assert (ends[0.0], ends[1.5], ends[20.0]) == (False, True, False)


def test_a_rephasing_grace_ends_on_a_fall_and_rejoins_the_reference_at_its_nearest_phase():
    flat = {"randomise_push": 2.0, "randomise_push_interval_s": 0.2, "randomise_push_grace_s": 0.05}
    seed = _seed_where(lambda: make_env("bolt", **flat), "randomise_push", "pushes",
                       lambda p: 5 <= min(p) < 10 and abs(p[min(p)][0]) > 1.0)
    env = make_env("bolt", **flat, randomise_push_rephase=True)
    u = env.unwrapped
    env.reset(seed=seed)
    first, half = min(u.randomisers["randomise_push"].pushes), u.cycle_steps // 2
    for t in range(first + 10):  # the push and its 10 steps of grace: the bound unchecked, the clock kept
        *_, term, _, info = env.step(np.zeros(6))
        assert not term and u._step - u._start_step == t + 1
    clock = u._step + 1
    *_, term, _, info = env.step(np.zeros(6))  # the grace ends: re-phased, then the bound checked
    s_G = info["com_state"]
    window = np.arange(max(0, clock - half), clock + half + 1)
    distance = [np.nanmax(np.where(np.isinf(u.bound.rho(k)), 0, np.abs(s_G - u.bound.centre(k)) / u.bound.rho(k)))
                for k in window]
    assert u._step == window[int(np.argmin(distance))] != clock
    assert np.array_equal(info["reference_state"], u.reference.state[u._step])
    assert term == (not u.bound.check(s_G, u._step).inside)
    # a fall in the grace ends the episode (violated "fall"); the unchecked grace without re-phasing runs on
    ends = {}
    for rephase in (False, True):
        env = make_env("bolt", randomise_push=0.01, randomise_push_grace_s=2.0, randomise_push_grace_rules=True,
                       randomise_push_rephase=rephase)
        env.reset(seed=3)
        env.unwrapped.randomisers["randomise_push"].pushes = {0: np.zeros(3)}  # a push of nothing: 2 s of grace
        for t in range(300):
            *_, term, _, info = env.step(np.zeros(6))  # no torque: Bolt falls
            if term:
                ends[rephase] = (t, info["violated"], env.unwrapped.sim.get_state()[0])
                break
    assert set(ends) == {True} and ends[True][1] == ("fall",)
    assert fallen(ends[True][2], u.robot.r0)


def test_draws_are_seeded_and_repeatable():
    actions = np.random.default_rng(2).uniform(-0.3, 0.3, (30, 6))
    a, b = make_env("bolt", epsilon=10.0, **ALL), make_env("bolt", epsilon=10.0, **ALL)
    ra, rb = rollout(a, actions, seed=4), rollout(b, actions, seed=4)
    assert all(np.array_equal(ra[k], rb[k]) for k in ra)
    draws = lambda env: (env.unwrapped.randomisers["randomise_payload"].load,  # noqa: E731
                         env.unwrapped.randomisers["randomise_friction"].friction)
    a.reset(seed=4), b.reset(seed=4)
    assert draws(a) == draws(b)
    b.reset(seed=5)
    assert draws(a) != draws(b)
    a.close(), b.close()


def test_off_by_default_and_the_robust_preset():
    assert EnvConfig.from_flat().randomisation.terms() == [] and make_env("bolt").unwrapped.randomisers == {}
    config = preset_config("robust", robot="solo")
    env = make_config_env(config)
    assert set(env.unwrapped.randomisers) == {"randomise_payload", "randomise_friction", "randomise_strength",
                                              "randomise_latency", "randomise_push"}
    env.close()
    nominal = config.nominal()
    assert EnvConfig.from_flat(**{n: getattr(nominal, n) for n in EnvConfig.flat_fields() if hasattr(nominal, n)}) \
        .randomisation.terms() == []
    assert {k: v for k, v in nominal.to_dict().items() if not k.startswith("randomise_")} == \
        {k: v for k, v in config.to_dict().items() if not k.startswith("randomise_")}


def test_the_grace_excuses_the_contact_rules_only_with_grace_rules():
    fields = {"randomise_push": 0.01, "randomise_push_grace_s": 2.0, "clock": "legs", "stance_bound": True}
    ends = {}
    for rules in (False, True):
        env = make_env("bolt", **fields, randomise_push_grace_rules=rules)
        env.reset(seed=3)
        env.unwrapped.randomisers["randomise_push"].pushes = {0: np.zeros(3)}  # a push of nothing at step 0: 2 s of grace
        for t in range(300):
            *_, term, trunc, info = env.step(np.zeros(6))
            if term or trunc:
                ends[rules] = (t, info["violated"])
                break
        env.close()
    assert ends[False][1] == ("stance_legs",) and ends[False][0] < 300  # the stance rule is checked in the grace
    assert set(ends) == {False}  # with grace_rules neither the bound nor the stance rule ends it in those 300 steps


def test_the_pushes_curriculum_gives_training_episodes_their_pushes_from_its_env_step(tmp_path):
    """Off, an episode is the nominal one step for step (its pushes drawn and dropped, so the next
    episode's draws are the same); the trainer switches them on at ``randomise_push_from``."""
    from symslip.sac import SACConfig, Trainer

    flat = {"randomise_push": 2.0, "randomise_push_interval_s": 0.2}
    seed = _seed_where(lambda: make_env("bolt", **flat), "randomise_push", "pushes", lambda p: min(p) < 10)

    def episode(env, reset_seed=None):
        env.reset(seed=reset_seed)
        return [env.step(np.full(6, 0.1))[4]["com_state"] for _ in range(30)]

    pushed, nominal, off = make_env("bolt", **flat), make_env("bolt"), make_env("bolt", **flat)
    off.unwrapped.set_pushes(False)
    assert all(np.array_equal(a, b) for a, b in zip(episode(off, seed), episode(nominal, seed)))
    assert off.unwrapped.randomisers["randomise_push"].pushes == {}
    first = episode(pushed, seed)
    assert not all(np.array_equal(a, b) for a, b in zip(first, episode(nominal, seed)))
    off.unwrapped.set_pushes(True)  # the next episode's draws: those of an env that pushed all along
    assert all(np.array_equal(a, b) for a, b in zip(episode(off), episode(pushed)))
    with pytest.raises(ValueError, match="set_pushes: the env's config has no randomise_push"):
        nominal.unwrapped.set_pushes(True)
    for env in (pushed, nominal, off):
        env.close()

    config = SACConfig(robot="bolt", randomise_push=0.3, randomise_push_from=400, n_envs=2, warmup_steps=10,
                       batch_size=8, hidden=(8, 8), eval_interval=0, total_steps=1000)
    trainer = Trainer(config, tmp_path / "run")
    envs = [e.unwrapped for e in trainer.collector.envs.envs]
    actives = []
    for step in (0, 398, 400, 900):
        trainer.step = step
        trainer._next_actions()
        actives.append([e.randomisers["randomise_push"].active for e in envs])
    assert actives == [[False, False], [False, False], [True, True], [True, True]]
    with pytest.raises(ValueError, match="randomise_push_from"):
        SACConfig(randomise_push_from=1000)  # a curriculum for pushes that are off
    with pytest.raises(ValueError, match="randomise_push_from"):
        SACConfig(randomise_push=0.3, randomise_push_from=-1)


@pytest.mark.parametrize("fields, field", [
    ({"randomise_payload": 1.5}, "randomise_payload"), ({"randomise_payload": -0.1}, "randomise_payload"),
    ({"randomise_friction": (1.2, 0.5)}, "randomise_friction"), ({"randomise_friction": (0.0, 1.0)}, "randomise_friction"),
    ({"randomise_friction": 0.5}, "randomise_friction"), ({"randomise_strength": 1.0}, "randomise_strength"),
    ({"randomise_latency": 1.5}, "randomise_latency"), ({"randomise_latency": 11}, "randomise_latency"),
    ({"randomise_latency": -1}, "randomise_latency"), ({"randomise_push": 3.0}, "randomise_push"),
    ({"randomise_push": float("nan")}, "randomise_push"), ({"randomise_push": "fast"}, "randomise_push"),
    ({"randomise_push": 0.3, "randomise_push_interval_s": 0.0}, "randomise_push_interval_s"),
    ({"randomise_push": 0.3, "randomise_push_grace_s": 5.0}, "randomise_push_grace_s"),
    ({"randomise_push_interval_s": 2.0}, "randomise_push_interval_s"),
    ({"randomise_push_grace_rules": True}, "randomise_push_grace_rules"),
    ({"randomise_push": 0.3, "randomise_push_grace_rules": True}, "randomise_push_grace_rules"),
    ({"randomise_push_widen": 3.0}, "randomise_push_widen"),
    ({"randomise_push": 0.3, "randomise_push_widen": 3.0}, "randomise_push_widen"),
    ({"randomise_push": 0.3, "randomise_push_grace_s": 0.5, "randomise_push_widen": 0.5}, "randomise_push_widen"),
    ({"randomise_push": 0.3, "randomise_push_grace_s": 0.5, "randomise_push_widen": 50.0}, "randomise_push_widen"),
    ({"randomise_push_rephase": True}, "randomise_push_rephase"),
    ({"randomise_push": 0.3, "randomise_push_rephase": True}, "randomise_push_rephase"),
    ({"randomise_push": 0.3, "randomise_push_grace_s": 0.5, "randomise_push_rephase": "yes"}, "randomise_push_rephase")])
def test_bad_values_are_one_line_errors_naming_the_field(fields, field):
    with pytest.raises(ValueError, match=field) as err:
        EnvConfig.from_flat(**fields)
    assert "\n" not in str(err.value)


def test_a_payload_heavier_than_the_base_is_named():
    with pytest.raises(ValueError, match="randomise_payload = 0.6 would leave bolt's base without mass"):
        make_env("bolt", randomise_payload=0.6)


def test_friction_range_from_the_command_line(capsys):
    from symslip.cli import main

    for given in ("[0.5,1.2]", "0.5,1.2"):
        assert main(["train", "--robot", "solo", "--print-config", "--set", f"randomise_friction={given}",
                     "--out", "unused"]) == 0
        line = next(l for l in capsys.readouterr().out.splitlines() if l.startswith("randomise_friction"))
        assert line.split()[1:] == ["[0.5,1.2]", "given"]
    assert main(["train", "--robot", "solo", "--print-config", "--set", "randomise_friction=0.5",
                 "--out", "unused"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "randomise_friction expects two numbers" in err[0]


def test_evaluations_run_the_nominal_task():
    from symslip.analysis.evaluate import random_policy_lengths

    nominal = preset_config("default", robot="solo")
    randomised = preset_config("robust", robot="solo", randomise_payload=0.5, randomise_friction=(0.3, 0.4))
    assert randomised.nominal() == dataclasses.replace(nominal, preset="robust", flight_reward=0.5)  # a trot's lever
    assert random_policy_lengths(randomised, episodes=3) == random_policy_lengths(nominal, episodes=3)
