"""The training loop: collect (N envs), update at a replay ratio, evaluate, checkpoint, resume bit-exactly.

Run folder::

    config.json      resolved SACConfig (target entropy, env epsilon filled in)
    metrics.csv      per-episode rows (step, episode, return, length) and every
                     ``log_interval`` steps a loss row (q_loss, actor_loss, sym_loss, alpha_loss, alpha, entropy)
    eval.csv         every ``eval_interval`` steps: deterministic episodes on held-aside seeds at the task's ε
                     (step, wall_s, mean/min/max length, mean return), on the nominal model (no randomisation)
    tb/              TensorBoard events of the same scalars
    checkpoints/     the latest checkpoint and a ``latest`` pointer (atomic); a finished run
                     (steps, budget or ``stop_eval_length`` reached) saves one where it stopped,
                     so resuming it with more steps continues from there
    provenance.json  per start and resume: its env step, threads, CPU, packages, git commit
                     (:mod:`symslip.sac.provenance`: runs are bit-exact on one CPU type, not across)
    policy.pt        the final actor, also exported to a plain MLPActor (``plain_actor``); for a
                     stopped run, :func:`policy_from_checkpoint` writes it from the latest checkpoint

Exact resume: checkpoints are taken every ``checkpoint_interval`` steps at a collector restart
(running episodes are cut there, as a time limit, and logged; pending n-step windows are emitted
with them), episode k is reset with a seed
derived from (seed, k), and every RNG, optimizer and the replay buffer are saved, so a run
killed at any point and resumed ends with bit-identical parameters and metrics, with any number
of envs and env workers. Only ``wall_s`` in eval.csv differs (it counts the time actually spent).

Env workers (``env_workers`` ≥ 1): the envs step in worker processes while the learner runs the
updates owed for the previous collector steps (:meth:`Trainer.run`); the behaviour policy lags one
collector step behind the ``env_workers=0`` loop's, deterministically, so runs with 1, 2, … workers
are identical to each other but not to the in-process loop. The updates still owed are run before
every checkpoint, so no checkpoint owes one and resume stays exact.
"""
from __future__ import annotations

import csv
import dataclasses
import math
import os
import time
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from tqdm import tqdm

from symslip.nets import export
from symslip.sac import cores
from symslip.sac.buffer import Replay
from symslip.sac.checkpoint import (CheckpointError, check_compatible, latest_checkpoint, load_checkpoint,
                                    save_checkpoint, save_policy)
from symslip.sac.collector import Collector, episode_seed
from symslip.sac.config import SACConfig
from symslip.sac.nstep import NStepReturns
from symslip.sac.provenance import provenance, record
from symslip.sac.symmetry import Augment, SymmetryLoss, make_networks
from symslip.sac.update import UPDATES, SACAgent, TwoThreads
from symslip.sac.workers import EnvWorkers
from symslip.seeds import EVAL_SEED  # the periodic evaluation's starts (which stop_eval_length reads)

EnvFactory = Callable[..., gym.Env]
"""``env_fn(config, render_mode=None) -> gym.Env``; the trainer passes only the config."""
METRICS = ["step", "episode", "return", "length", "q_loss", "actor_loss", "sym_loss", "alpha_loss", "alpha", "entropy"]
EVAL_METRICS = ["step", "wall_s", "length", "min_length", "max_length", "return"]
BEST_POLICY = "best_policy.pt"  # the policy of the best periodic evaluation so far (its row under "eval")


class TrainingDiverged(RuntimeError):
    """A loss became NaN or infinite; the last good checkpoint is left untouched."""


def make_config_env(config: SACConfig, render_mode: str | None = None) -> gym.Env:
    """The symslip locomotion env that ``config`` describes: its env fields, those that
    :meth:`symslip.envs.EnvConfig.from_flat` names, and ``env_kwargs``."""
    from symslip.envs import EnvConfig, make_env

    flat = {name: getattr(config, name) for name in EnvConfig.flat_fields() if hasattr(config, name)}
    return make_env(config.robot, render_mode=render_mode, **flat, **config.env_kwargs)


def resolve_device(name: str) -> torch.device:
    """"auto" → cuda when available, else cpu; "cuda" without a GPU is an error."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ValueError("device 'cuda' requested but torch sees no CUDA GPU; use 'cpu' or 'auto'")
    return torch.device(name)


def learner_threads(config: SACConfig) -> int:
    """torch's intra-op threads for a run: ``config.threads``, or for 0 the OMP_NUM_THREADS of the
    environment where set (schedulers such as Ray set it per trial), else the cores this process may
    run on less one per env worker (each worker steps its envs on a core of its own), or with
    ``affinity="split"`` all of them (the workers share the actor-step thread's half)."""
    if config.threads:
        return config.threads
    if os.environ.get("OMP_NUM_THREADS", "").isdigit() and int(os.environ["OMP_NUM_THREADS"]) > 0:
        return int(os.environ["OMP_NUM_THREADS"])
    reserved = 0 if config.affinity == "split" else config.env_workers
    return max(1, len(cores.allowed()) - reserved)


def curriculum_epsilon(config: SACConfig, step: int) -> float | None:
    """The bound's ε at env step ``step``: linear from ``epsilon_start`` to ``epsilon`` over
    ``curriculum_steps``, then ``epsilon``; None when there is no curriculum."""
    if config.epsilon_start is None or config.curriculum_steps <= 0 or config.epsilon is None:
        return None
    frac = min(1.0, step / config.curriculum_steps)
    return config.epsilon_start + frac * (config.epsilon - config.epsilon_start)


@torch.no_grad()
def deterministic_lengths(actor: torch.nn.Module, env: gym.Env, episodes: int, seed: int = EVAL_SEED
                          ) -> tuple[list[int], list[float]]:
    """Lengths and returns of ``episodes`` episodes of a = tanh(μ(s)) on seeds episode_seed(seed, k)."""
    lengths, returns = [], []
    for k in range(episodes):
        obs, _ = env.reset(seed=episode_seed(seed, k))
        done, t, ret = False, 0, 0.0
        while not done:
            mean, _ = actor(torch.as_tensor(obs, dtype=torch.float32))
            obs, r, term, trunc, _ = env.step(torch.tanh(mean).numpy())
            done, t, ret = term or trunc, t + 1, ret + float(r)
        lengths.append(t)
        returns.append(ret)
    return lengths, returns


def run_meta(env: gym.Env, config: SACConfig) -> dict:
    """What a checkpoint must agree on with the run that loads it."""
    sym = env.unwrapped.symmetry
    robot = getattr(env.unwrapped, "robot", None)
    # A robot env names its robot; any other env its gymnasium id (config.robot only describes symslip envs).
    name = robot.name if robot is not None else env.spec.id if env.spec is not None else config.robot
    return {"robot": name, "obs_dim": sym.obs_layout.size,
            "act_dim": sym.action_layout.size, "equivariant": "equivariant" in config.modes,
            "hidden": list(config.hidden), "critic_norm": config.critic_norm,
            "targets": meta_targets(config)}


def meta_targets(config: SACConfig) -> bool:
    """Whether the agent has target critics (every update but CrossQ's)."""
    return config.update != "crossq"


class Trainer:
    """Symmetric SAC on ``config.n_envs`` envs ``env_fn(config)`` (default: :func:`make_config_env`),
    writing to ``run_dir``.

    The env must expose ``env.unwrapped.symmetry`` (a :class:`symslip.Symmetry`) and act in [−1, 1]^n.
    ``resume=True`` continues from the run folder's latest checkpoint. After :meth:`run`, ``stop_reason``
    says why it stopped: ``"steps"`` (``total_steps``), ``"reached"`` (``stop_eval_length``) or
    ``"budget"`` (``time_limit_s``, counting the training time the run spent before each resume).
    """

    def __init__(self, config: SACConfig, run_dir: Path, env_fn: EnvFactory | None = None,
                 resume: bool = False) -> None:
        self.config, self.run_dir = dataclasses.replace(config), Path(run_dir)  # resolved below, caller's kept
        if not resume and (self.run_dir / "config.json").exists():
            raise ValueError(f"{self.run_dir} already holds a run; resume it (--resume {self.run_dir}) "
                             f"or choose another output folder")
        self.env_fn = env_fn or make_config_env
        local: list[gym.Env] = []  # envs in this process
        workers: EnvWorkers | None = None
        self.eval_env: gym.Env | None = None
        try:
            local.append(self.env_fn(self.config))  # with env workers: spaces, symmetry, run_meta; never stepped
            if self.config.env_workers:  # forked before this process starts threads (TensorBoard's writer)
                workers = EnvWorkers(lambda: self.env_fn(self.config), self.config.n_envs, self.config.env_workers)
            else:
                local.extend(self.env_fn(self.config) for _ in range(self.config.n_envs - 1))
            self.env = local[0]
            self._setup(resume, local if workers is None else workers)
        except BaseException:
            if workers is not None:
                workers.close()
            for env in local:
                env.close()
            raise

    def _setup(self, resume: bool, envs: list[gym.Env] | EnvWorkers) -> None:
        config = self.config
        space = self.env.action_space
        if not (isinstance(space, gym.spaces.Box) and np.all(space.low == -1) and np.all(space.high == 1)):
            raise ValueError(f"SAC needs actions in [-1, 1]^n, the env has {space}")
        self.symmetry = self.env.unwrapped.symmetry
        self.meta = run_meta(self.env, config)
        if config.target_entropy is None:
            config.target_entropy = -float(self.meta["act_dim"])
        if config.epsilon is None:
            config.epsilon = getattr(getattr(self.env.unwrapped, "bound", None), "epsilon", None)
        if config.epsilon_start is not None and not hasattr(self.env.unwrapped, "set_epsilon"):
            raise ValueError("epsilon_start (bound curriculum) needs an env with set_epsilon(epsilon)")
        self.device = resolve_device(config.device)

        modes = config.modes
        torch.manual_seed(config.seed)
        self.agent = SACAgent(*make_networks(self.symmetry, "equivariant" in modes, config.hidden, config.critic_norm),
                              lr=config.lr, init_alpha=config.init_alpha, device=self.device,
                              targets=meta_targets(config), adam_beta1=config.adam_beta1)
        # Collection runs on CPU; with a learner elsewhere the collector acts with a CPU copy.
        self.behaviour = self.agent.actor if self.device.type == "cpu" else export(self.agent.actor).cpu()
        self.augment = Augment(self.symmetry) if "augment" in modes else None
        self.sym_loss = SymmetryLoss(self.symmetry, config.sym_loss_weight) if "loss" in modes else None
        self.buffer = Replay(config.buffer_size, config.batch_size, seed=config.seed + 1)
        self.collector = Collector(envs, config.seed, config.exploration, config.noise_beta, config.max_episode_steps)
        self.nstep = NStepReturns(len(envs), config.n_step, config.gamma) if config.n_step > 1 else None
        if config.eval_interval:  # on the nominal model: randomisation is the training envs'
            self.eval_env = self.env_fn(config.nominal())
        self.np_rng = np.random.default_rng(config.seed)
        self.step = self.episode = self.updates = self.checkpoint_step = 0
        self.update_credit = self.elapsed = 0.0
        self.last_stats: dict[str, float] = {}
        self.stop_reason: str | None = None  # set by run()
        self._task_now: dict = {}  # the task settings given to the envs so far (`_next_actions`)
        self.two_threads: TwoThreads | None = None  # run()'s second learner thread (update="simultaneous")
        self.checkpoint_path: Path | None = None
        self.best_eval_length = -math.inf  # of the periodic evaluation; its policy is RUN/best_policy.pt

        metrics, evals = self.run_dir / "metrics.csv", self.run_dir / "eval.csv"
        if resume:
            self._restore(metrics, evals)
        else:
            self.run_dir.mkdir(parents=True, exist_ok=True)
            metrics.write_text(",".join(METRICS) + "\n")
            evals.write_text(",".join(EVAL_METRICS) + "\n")
        config.save(self.run_dir / "config.json")
        self._metrics_file, self._eval_file = open(metrics, "a", newline=""), open(evals, "a", newline="")
        self._metrics, self._evals = csv.writer(self._metrics_file), csv.writer(self._eval_file)
        from torch.utils.tensorboard import SummaryWriter

        self.tb = SummaryWriter(str(self.run_dir / "tb"), purge_step=self.step if resume else None)

    def _restore(self, metrics: Path, evals: Path) -> None:
        path = latest_checkpoint(self.run_dir)
        if path is None:
            raise CheckpointError(f"{self.run_dir} has no checkpoint to resume from "
                                  f"(looked for {self.run_dir / 'checkpoints' / 'latest'})")
        state = load_checkpoint(path)
        check_compatible(state["meta"], self.meta, path)
        self.agent.load_state_dict(state["agent"])
        self.agent.load_optim_state_dict(state["optim"])
        self.buffer.load_state_dict(state["buffer"])
        torch.set_rng_state(state["torch_rng"])
        self.np_rng.bit_generator.state = state["numpy_rng"]
        for key in ("step", "episode", "updates", "update_credit", "last_stats", "elapsed"):
            setattr(self, key, state[key])
        self.checkpoint_step, self.checkpoint_path = self.step, path
        for file, key in ((metrics, "metrics_bytes"), (evals, "eval_bytes")):
            with open(file, "r+b") as f:  # drop rows logged after the checkpoint; they will be rewritten
                f.truncate(state[key])
        best = self.run_dir / BEST_POLICY
        if best.is_file():  # a best policy stays the best even if its evaluation came after the checkpoint
            self.best_eval_length = load_checkpoint(best)["eval"]["length"]

    def _save(self) -> None:
        self._metrics_file.flush()
        self._eval_file.flush()
        self.tb.flush()
        state = {"meta": self.meta, "config": self.config.to_dict(), "agent": self.agent.state_dict(),
                 "optim": self.agent.optim_state_dict(), "buffer": self.buffer.state_dict(),
                 "torch_rng": torch.get_rng_state(), "numpy_rng": self.np_rng.bit_generator.state,
                 "step": self.step, "episode": self.episode, "updates": self.updates,
                 "update_credit": self.update_credit, "last_stats": self.last_stats, "elapsed": self.elapsed,
                 "metrics_bytes": self._metrics_file.tell(), "eval_bytes": self._eval_file.tell()}
        self.checkpoint_path = save_checkpoint(self.run_dir, state, self.step)
        self.checkpoint_step = self.step

    def _log(self, row: dict, prefix: str, writer=None, columns: list[str] = METRICS) -> None:
        (writer or self._metrics).writerow([row.get(k, "") for k in columns])
        for k, v in row.items():
            if k not in ("step", "episode"):
                self.tb.add_scalar(f"{prefix}/{k}", v, self.step)

    def _log_episodes(self, episodes) -> None:
        for ep in episodes:
            self._log({"step": self.step, "episode": ep.index, "return": ep.ret, "length": ep.length}, "episode")

    def _update(self) -> None:
        cfg = self.config
        batch = self.buffer.sample().to(self.device)
        extra = {"threads": self.two_threads} if self.two_threads is not None else {}  # run() made it
        if cfg.update == "crossq":
            extra["actor_step"] = self.updates % cfg.policy_delay == 0
        stats = UPDATES[cfg.update](self.agent, batch, cfg.gamma, cfg.tau, cfg.target_entropy, self.augment,
                                    self.sym_loss, **extra)
        self.updates += 1
        self.last_stats = {**self.last_stats, **{k: v.item() for k, v in stats.items()}}
        if not all(map(math.isfinite, self.last_stats.values())):
            where = (f"last good checkpoint: {self.checkpoint_path} (step {self.checkpoint_step})"
                     if self.checkpoint_path else "no checkpoint had been written")
            raise TrainingDiverged(f"non-finite loss at step {self.step} (update {self.updates}): "
                                   f"{self.last_stats}; training stopped, {where}")

    def _store(self, batch) -> None:
        """The collector step's transitions into the replay (through the n-step windows, if any)."""
        if self.nstep is None:
            self.buffer.add_batch(batch.obs, batch.action, batch.reward, batch.next_obs, batch.terminated)
            return
        self._add_rows(self.nstep.push(batch.obs, batch.action, batch.reward, batch.next_obs, batch.terminated,
                                       batch.ended))

    def _add_rows(self, rows: dict | None) -> None:
        if rows is not None:
            self.buffer.add_batch(**rows)

    def _restart(self) -> None:
        """Restart the collector at the next episode number (see module docstring)."""
        self.collector.restart(self.episode)
        self.episode = self.collector.next_episode

    def _pay_updates(self) -> None:
        """Run the gradient updates owed: one per whole unit of ``update_credit``."""
        if self.update_credit < 1.0:
            return
        while self.update_credit >= 1.0:
            self.update_credit -= 1.0
            self._update()
        if self.behaviour is not self.agent.actor:
            self.behaviour.load_state_dict(export(self.agent.actor).state_dict())

    def _next_actions(self) -> np.ndarray:
        """The task schedule for the next collector step (the ε curriculum, the bound's rules and the
        training pushes switched on from their env steps), set where it changes, then the step's actions:
        uniform in the warm-up, else the behaviour policy's."""
        cfg, collector = self.config, self.collector
        eps = curriculum_epsilon(cfg, self.step)
        if eps is not None and eps != self._task_now.get("epsilon"):  # constant once the curriculum has ended
            collector.set_task(epsilon=eps)
            self._task_now["epsilon"] = eps
        for rule, start in (("stance_bound", cfg.stance_bound_from), ("flight_bound", cfg.flight_bound_from),
                            ("pushes", cfg.randomise_push_from)):
            on = self.step >= start
            if start and on != self._task_now.get(rule):  # the rule's curriculum: on from env step `start`
                collector.set_task(**{rule: on})
                self._task_now[rule] = on
        if self.step < cfg.warmup_steps:
            return self.np_rng.uniform(-1.0, 1.0, (len(collector), self.meta["act_dim"])).astype(np.float32)
        return collector.policy_actions(self.behaviour)

    def _cut_and_save(self, t0: float) -> None:
        """Pay the owed updates, cut the running episodes and save a checkpoint."""
        self._pay_updates()  # only env workers leave updates owed here; saved states never owe one
        if self.nstep is not None:  # pending n-step windows end with their cut episodes
            self._add_rows(self.nstep.flush(self.collector.obs))
        self._log_episodes(self.collector.cut())
        self.episode = self.collector.next_episode  # episodes started since the last restart included
        self.elapsed += time.perf_counter() - t0
        self._save()

    def _checkpoint(self, t0: float) -> float:
        """A checkpoint, then the collector restarted; returns the new timer origin."""
        self._cut_and_save(t0)
        self._restart()
        return time.perf_counter()

    def _evaluate(self, t0: float) -> dict:
        lengths, returns = deterministic_lengths(self.behaviour, self.eval_env, self.config.eval_episodes)
        row = {"step": self.step, "wall_s": round(self.elapsed + time.perf_counter() - t0, 2),
               "length": float(np.mean(lengths)), "min_length": min(lengths), "max_length": max(lengths),
               "return": float(np.mean(returns))}
        self._log(row, "eval", self._evals, EVAL_METRICS)
        self._eval_file.flush()
        if row["length"] > self.best_eval_length:
            self.best_eval_length = row["length"]
            save_policy(self.run_dir / BEST_POLICY, self.meta, self.config.to_dict(), self.step, self.agent.actor,
                        eval=row)
        return row

    def run(self, progress: bool = True, callback: Callable[[int], None] | None = None) -> SACAgent:
        """Train until ``config.total_steps`` env steps (or ``time_limit_s`` / ``stop_eval_length``);
        ``callback(step)`` after every collector step.

        With ``env_workers`` the updates owed for collector steps up to t − 1 run while the workers
        take step t, so the behaviour policy lags one collector step behind the in-process loop's,
        for every number of workers and independent of timing; the updates owed at a checkpoint or
        at the end are run there.
        """
        cfg, agent, collector = self.config, self.agent, self.collector
        overlap = cfg.env_workers > 0
        learning_starts = max(cfg.warmup_steps, cfg.batch_size)
        n = len(collector)
        threads, learner = torch.get_num_threads(), learner_threads(cfg)
        record(self.run_dir, provenance(self.step, learner, self.device.type))
        main_cores = None  # with affinity="split": this thread's cores before run() pinned it
        if cfg.update == "simultaneous" and learner >= 2 and self.device.type == "cpu":
            second = None
            if cfg.affinity == "split":
                main_cores = cores.allowed()
                first, second = cores.halves(main_cores)
                cores.pin(first)
                if isinstance(collector.envs, EnvWorkers):  # env workers in the actor step's idle time
                    for proc in collector.envs.procs:
                        cores.pin(second, proc.pid)
                        cores.idle_priority(proc.pid)
            self.two_threads = TwoThreads(agent, second)  # the critic and actor steps on a thread each,
            learner //= 2                                 # each with half the cores for its kernels
        torch.set_num_threads(learner)  # the numbers do not depend on either, only the speed
        t0 = time.perf_counter()
        bar = tqdm(total=cfg.total_steps, initial=self.step, disable=not progress, unit="step",
                   dynamic_ncols=True, desc=f"{self.meta['robot']} {cfg.symmetry}")
        try:
            if self.checkpoint_path is None:
                self._save()
            self._restart()
            stop = "steps"
            while self.step < cfg.total_steps:
                collector.step_async(self._next_actions())
                if overlap:
                    self._pay_updates()  # owed for the steps before this one, while the workers step
                batch = collector.step_wait()
                self._store(batch)
                self.step += n
                bar.update(n)
                if self.step >= learning_starts:
                    self.update_credit += cfg.utd_ratio * n
                if not overlap:
                    self._pay_updates()
                if self.step % cfg.log_interval < n and self.last_stats:
                    self._log({"step": self.step, **self.last_stats}, "train")
                self._log_episodes(batch.finished)
                if batch.finished:
                    ep = batch.finished[-1]
                    bar.set_postfix(ep=ep.index, ret=f"{ep.ret:.1f}", len=ep.length, refresh=False)
                if cfg.eval_interval and self.step % cfg.eval_interval < n:
                    row = self._evaluate(t0)
                    bar.set_postfix(eval_len=row["length"], refresh=False)
                    if cfg.stop_eval_length and row["length"] >= cfg.stop_eval_length:
                        stop = "reached"
                        break
                if cfg.time_limit_s and self.elapsed + time.perf_counter() - t0 >= cfg.time_limit_s:
                    stop = "budget"
                    break
                if self.step - self.checkpoint_step >= cfg.checkpoint_interval:
                    t0 = self._checkpoint(t0)
                if callback is not None:
                    callback(self.step)
            self.stop_reason = stop
            self._cut_and_save(t0)  # a finished run continues from where it stopped (--resume, more steps)
            self._finish()
        finally:
            bar.close()
            self.close()
            if self.two_threads is not None:
                self.two_threads.close()
                self.two_threads = None
            if main_cores is not None:
                cores.pin(main_cores)
            torch.set_num_threads(threads)
        return agent

    def _finish(self) -> None:
        save_policy(self.run_dir / "policy.pt", self.meta, self.config.to_dict(), self.step, self.agent.actor)

    def close(self) -> None:
        self._metrics_file.close()
        self._eval_file.close()
        self.tb.close()
        self.collector.close()
        if self.config.env_workers:
            self.env.close()
        if self.eval_env is not None:
            self.eval_env.close()


def policy_from_checkpoint(run_dir: Path, env_fn: EnvFactory | None = None) -> Path:
    """Write RUN/policy.pt from the run's latest checkpoint: the policy of a run stopped (killed)
    before it finished, small enough to keep without its replay buffer."""
    path = latest_checkpoint(run_dir)
    if path is None:
        raise CheckpointError(f"{run_dir} has no checkpoint to take a policy from")
    state = load_checkpoint(path)
    config = SACConfig.from_dict(state["config"])
    env = (env_fn or make_config_env)(config)
    try:
        symmetry = env.unwrapped.symmetry
        check_compatible(state["meta"], run_meta(env, config), path)
    finally:
        env.close()
    actor = make_networks(symmetry, state["meta"]["equivariant"], config.hidden, config.critic_norm)[0]
    actor.load_state_dict({k[len("actor."):]: v for k, v in state["agent"].items() if k.startswith("actor.")})
    return save_policy(Path(run_dir) / "policy.pt", state["meta"], state["config"], state["step"], actor)


def train(config: SACConfig, run_dir: Path, *, resume: bool = False, env_fn: EnvFactory | None = None,
          progress: bool = True, callback: Callable[[int], None] | None = None) -> Trainer:
    """Train (or with ``resume`` continue) a run in ``run_dir``; returns the finished :class:`Trainer`."""
    trainer = Trainer(config, run_dir, env_fn=env_fn, resume=resume)
    trainer.run(progress=progress, callback=callback)
    return trainer


def load_run_config(run_dir: Path) -> SACConfig:
    """The resolved config of an existing run folder."""
    path = Path(run_dir) / "config.json"
    if not path.is_file():
        raise FileNotFoundError(f"{run_dir} is not a symslip run folder (no config.json)")
    return SACConfig.load(path)
