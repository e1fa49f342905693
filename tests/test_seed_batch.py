"""Many seeds in one process: the batched update is each seed's own, a seed trained in a batch is the
experiment trained alone, a batch resumes bit for bit, a seed that stops leaves the others running."""
import copy
import csv
import dataclasses

import gymnasium as gym
import pytest
import torch
from tensordict import TensorDict

from symslip import load_robot, robot_symmetry
from symslip.sac import SACAgent, SymmetryLoss, load_checkpoint, latest_checkpoint, make_networks, train
from symslip.sac.batched import BatchedAgent, batched_sac_update
from symslip.sac.seed_batch import SeedBatch, seed_configs, train_seeds
from symslip.sac.update import sac_update, simultaneous_sac_update
from test_sac import ToySymmetricEnv, small_config, toy_env

torch.set_num_threads(1)


@pytest.fixture(scope="module", params=["bolt", "solo"])
def sym(request):
    return robot_symmetry(load_robot(request.param))


def _agents(sym, equivariant, n=3):
    agents = []
    for s in range(n):
        torch.manual_seed(s)
        agents.append(SACAgent(*make_networks(sym, equivariant, (64, 64), "layer"), lr=1e-3))
    return agents


def _batch(sym, g, rows=32):
    od, ad = sym.obs_layout.size, sym.action_layout.size
    return TensorDict(obs=torch.randn(rows, od, generator=g), action=torch.rand(rows, ad, generator=g) * 2 - 1,
                      reward=torch.randn(rows, generator=g), next_obs=torch.randn(rows, od, generator=g),
                      done=(torch.rand(rows, generator=g) < 0.1).float(), discount=torch.full((rows,), 0.97),
                      batch_size=[rows])


@pytest.mark.parametrize("equivariant, simultaneous", [(True, True), (True, False), (False, True), (False, False)])
def test_the_batched_update_is_each_seeds_own_update(sym, equivariant, simultaneous):
    """Three updates of three seeds stacked equal each seed's own update on its batch and noise, to float
    round-off (the simultaneous form's parameters usually bit for bit; the sequential single-seed form
    draws through torchrl's TanhNormal): parameters, α and Adam moments; the equivariant actors stay
    equivariant per seed."""
    agents = _agents(sym, equivariant)
    alone = [copy.deepcopy(a) for a in agents]
    ad = sym.action_layout.size
    reg = None if equivariant else SymmetryLoss(sym, 1.0)  # the non-equivariant nets with the paper's L_sym
    g = torch.Generator().manual_seed(0)
    stacked = None
    for it in range(3):
        batches, states = [_batch(sym, g) for _ in agents], []
        for k, (agent, batch) in enumerate(zip(alone, batches)):
            torch.manual_seed(100 * it + k)
            states.append(torch.get_rng_state())
            (simultaneous_sac_update if simultaneous else sac_update)(agent, batch, 0.99, 0.005, -ad, None, reg)
        stacked = stacked or BatchedAgent(agents, 1e-3)
        noise = []
        for state in states:
            torch.set_rng_state(state)
            noise.append((torch.randn(32, ad), torch.randn(32, ad)))
        stats = batched_sac_update(stacked, torch.stack(batches), torch.stack(batches),
                                   tuple(torch.stack(x) for x in zip(*noise)), 0.99, 0.005, -ad, reg, simultaneous)
        assert all(v.shape == (3,) for v in stats.values())
    stacked.write_back(agents)
    for mine, own in zip(agents, alone):
        a, b = mine.state_dict(), own.state_dict()
        assert max((a[k] - b[k]).abs().max().item() for k in a) <= 1e-5  # the steps move them by ~1e-3
        for name in ("actor_opt", "critic_opt", "alpha_opt"):
            sa, sb = getattr(mine, name).state_dict()["state"], getattr(own, name).state_dict()["state"]
            assert sa.keys() == sb.keys() and all(  # to 1e-5 of each moment's scale
                (sa[i][m] - sb[i][m]).abs().max() <= 1e-5 * sb[i][m].abs().max() for i in sa for m in sa[i])
    if equivariant:
        obs = torch.randn(3, 16, sym.obs_layout.size)
        mean, log_std = stacked.actor(obs)
        for g_ in sym.elements[1:]:
            m_mean, m_log_std = stacked.actor(sym.mirror_obs(obs, g_))
            assert (m_mean - sym.mirror_action(mean, g_)).abs().max() < 1e-5
            assert (m_log_std.exp() - sym.mirror_std(log_std.exp(), g_)).abs().max() < 1e-5


def _run_rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def _config(**kw):
    return small_config(**{"total_steps": 600, "symmetry": "equivariant", "n_envs": 3, "utd_ratio": 0.5,
                           "exploration": "pink", "eval_interval": 150, "n_step": 3, "critic_norm": "layer",
                           "update": "simultaneous", "threads": 1, **kw})


@pytest.mark.parametrize("symmetry, update, steps, threads", [("equivariant", "simultaneous", 600, 2),
                                                             ("loss+augment", "sequential", 400, 1)])
def test_a_seed_in_a_batch_is_the_experiment_trained_alone(tmp_path, symmetry, update, steps, threads):
    """Same transitions, batches and noises as the seed's own run (its RNG streams are its own): the same
    episodes and evaluations at the same env steps, the same files, weights equal to float round-off
    grown over the run (two threads: the actor step on the second, as in the default preset)."""
    config = _config(symmetry=symmetry, update=update, total_steps=steps, threads=threads)
    batch = train_seeds(config, [3, 4], tmp_path / "batch", env_fn=toy_env(), progress=False)
    assert batch.stop_reasons == ["steps", "steps"]
    for k, seed in enumerate((3, 4)):
        alone = train(dataclasses.replace(config, seed=seed), tmp_path / f"alone{seed}", env_fn=toy_env(),
                      progress=False)
        mine, own = tmp_path / "batch" / f"seed{seed}", tmp_path / f"alone{seed}"
        assert sorted(p.name for p in mine.iterdir()) == sorted(p.name for p in own.iterdir())
        rows = [_run_rows(run / "metrics.csv") for run in (mine, own)]
        assert [(r["step"], r["episode"], r["length"]) for r in rows[0]] == \
            [(r["step"], r["episode"], r["length"]) for r in rows[1]]
        returns = [[float(r["return"]) for r in rs if r["return"]] for rs in rows]
        assert max(abs(a - b) for a, b in zip(*returns)) < 1e-3 * max(map(abs, returns[1]))
        evals = [_run_rows(run / "eval.csv") for run in (mine, own)]
        assert [r["step"] for r in evals[0]] == [r["step"] for r in evals[1]]
        a, b = batch.trainers[k].agent.state_dict(), alone.agent.state_dict()
        assert max((a[n] - b[n]).abs().max().item() for n in a) < 1e-2
        assert load_checkpoint(latest_checkpoint(mine))["step"] == load_checkpoint(latest_checkpoint(own))["step"]


def test_a_killed_batch_resumes_bit_for_bit(tmp_path):
    config = _config()
    straight = train_seeds(config, [3, 4], tmp_path / "straight", env_fn=toy_env(), progress=False)

    def kill(step):
        if step == 471:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        train_seeds(config, [3, 4], tmp_path / "killed", env_fn=toy_env(), progress=False, callback=kill)
    assert not (tmp_path / "killed" / "seed3" / "policy.pt").exists()
    resumed = train_seeds(config, [3, 4], tmp_path / "killed", resume=True, env_fn=toy_env(), progress=False)
    for a, b, seed in zip(straight.trainers, resumed.trainers, (3, 4)):
        sa, sb = a.agent.state_dict(), b.agent.state_dict()
        assert all(torch.equal(sa[k], sb[k]) for k in sa)
        for name in ("metrics.csv",):
            assert (tmp_path / "straight" / f"seed{seed}" / name).read_text() == \
                (tmp_path / "killed" / f"seed{seed}" / name).read_text()
    with pytest.raises(ValueError, match="every seed in .* has finished"):
        train_seeds(config, [3, 4], tmp_path / "killed", resume=True, env_fn=toy_env())


def test_a_seed_that_diverges_leaves_the_others_running(tmp_path):
    """Seed 4's rewards turn NaN at env step 300: it stops with its last good checkpoint, the others
    train to the end, unaffected (the same weights as the batch without seed 4, to round-off)."""
    def env_fn(config, render_mode=None):
        nan = 100 if config.seed == 4 else None  # per env: 3 envs -> ~300 env steps
        return gym.wrappers.TimeLimit(ToySymmetricEnv(config.robot, nan_at_step=nan), config.max_episode_steps)

    config = _config(total_steps=450)
    batch = train_seeds(config, [3, 4, 5], tmp_path / "b", env_fn=env_fn, progress=False)
    assert batch.stop_reasons == ["steps", "diverged", "steps"]
    assert not (tmp_path / "b" / "seed4" / "policy.pt").exists() and latest_checkpoint(tmp_path / "b" / "seed4")
    assert all((tmp_path / "b" / f"seed{s}" / "policy.pt").is_file() for s in (3, 5))
    pair = train_seeds(config, [3, 5], tmp_path / "pair", env_fn=env_fn, progress=False)
    for a, b in zip((batch.trainers[0], batch.trainers[2]), pair.trainers):
        sa, sb = a.agent.state_dict(), b.agent.state_dict()
        assert max((sa[k] - sb[k]).abs().max().item() for k in sa) < 1e-3


def test_a_seed_batch_names_what_it_cannot_batch(tmp_path):
    with pytest.raises(ValueError, match="seed 4 differs in lr"):
        SeedBatch([_config(seed=3), _config(seed=4, lr=1e-3)], [tmp_path / "a", tmp_path / "b"], env_fn=toy_env())
    with pytest.raises(ValueError, match="update 'sequential' or 'simultaneous', not 'crossq'"):
        SeedBatch(seed_configs(_config(update="crossq", critic_norm="batch_renorm"), [0]), [tmp_path / "c"],
                  env_fn=toy_env())
    with pytest.raises(ValueError, match="seeds must be distinct"):
        seed_configs(_config(), [1, 1])


def test_cli_seeds_parse_and_bad_input_is_named(tmp_path, capsys):
    from symslip.cli import main as cli, parse_seeds

    assert parse_seeds("0-4") == [0, 1, 2, 3, 4] and parse_seeds("0-2,7") == [0, 1, 2, 7] and parse_seeds("5") == [5]
    for bad, message in (("0-x", "'0-x' is no seed or range"), ("1,1", "the seeds must be distinct")):
        assert cli(["train", "--seeds", bad, "--out", str(tmp_path / "b")]) == 2
        assert message in capsys.readouterr().err
    assert cli(["train", "--seeds", "0-1", "--seed", "3", "--out", str(tmp_path / "b")]) == 2
    assert "give neither --seed nor --resume" in capsys.readouterr().err
    assert not (tmp_path / "b").exists()


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA GPU")
def test_a_seed_batch_learns_on_a_gpu_with_its_envs_on_the_cpu(tmp_path):
    """The learner on CUDA, the collectors acting with CPU copies of the actors: each seed's run finishes
    with a policy, and its CPU copy is its learner's actor."""
    batch = train_seeds(_config(device="cuda", threads=1), [3, 4], tmp_path, env_fn=toy_env(), progress=False)
    assert batch.stop_reasons == ["steps", "steps"]
    for t in batch.trainers:
        assert next(t.agent.actor.parameters()).is_cuda and (t.run_dir / "policy.pt").is_file()
        obs = torch.randn(4, t.meta["obs_dim"])
        assert torch.allclose(t.behaviour(obs)[0], t.agent.actor(obs.cuda())[0].cpu(), atol=1e-5)
