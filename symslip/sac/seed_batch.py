"""Many seeds of one configuration trained in one process, with one batched update for all of them.

:class:`SeedBatch` runs N :class:`Trainer`\\ s side by side (their own envs, collector, replay buffer,
n-step windows, RNG streams, run folder) and replaces their N updates by one
:func:`symslip.sac.batched.batched_sac_update` of a :class:`BatchedAgent`. Each seed is the experiment
a single run of its configuration is: the same env-step accounting, replay ratio, evaluations,
checkpoints and stopping rules, and every draw from its own streams in the same order (torch's
global RNG is swapped in per seed around its collection, its batch and its update noise), so the
seed's transitions, batches and noises are the single run's; only float round-off of the batched
matmuls differs. Run folders have a single run's format (config.json, metrics.csv, eval.csv,
checkpoints, policy.pt): a seed trained in a batch resumes alone, or in a batch, and a single run's
folder resumes in one. A seed that stops (steps, budget, ``stop_eval_length`` reached, diverged)
leaves the batch; the others go on. ``wall_s`` and the time budget count the batch's wall-clock.
"""
from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from pathlib import Path

import torch
from tqdm import tqdm

from symslip.nets import export
from symslip.sac.batched import BatchedAgent, batched_sac_update
from symslip.sac.config import SACConfig
from symslip.sac.provenance import provenance, record
from symslip.sac.trainer import EnvFactory, Trainer, learner_threads
from symslip.sac.update import TwoThreads

BATCHED_UPDATES = ("sequential", "simultaneous")
"""SACConfig.update values a seed batch runs (CrossQ's has no targets and a policy delay: not batched)."""


def seed_configs(config: SACConfig, seeds: Sequence[int]) -> list[SACConfig]:
    """``config`` once per seed."""
    if len(set(seeds)) != len(seeds) or not seeds:
        raise ValueError(f"seeds must be distinct and at least one, got {list(seeds)}")
    return [dataclasses.replace(config, seed=int(s)) for s in seeds]


def _rng_state(device: torch.device) -> tuple:
    return torch.get_rng_state(), torch.cuda.get_rng_state(device) if device.type == "cuda" else None


class SeedBatch:
    """Seeds ``configs`` (one configuration, seeds apart) trained together, seed k in ``run_dirs[k]``.

    ``resume``: a folder holding a run resumes from its latest checkpoint (others start fresh).
    After :meth:`run`, ``stop_reasons[k]`` says why seed k stopped (a :class:`Trainer`'s reasons, or
    ``"diverged"``, its last good checkpoint left as it was)."""

    def __init__(self, configs: Sequence[SACConfig], run_dirs: Sequence[Path], env_fn: EnvFactory | None = None,
                 resume: bool = False) -> None:
        if len(configs) != len(run_dirs) or not configs:
            raise ValueError(f"{len(configs)} configurations for {len(run_dirs)} run folders")
        first = dataclasses.replace(configs[0], seed=0)
        for c in configs:
            if dataclasses.replace(c, seed=0) != first:
                diff = [f.name for f in dataclasses.fields(c) if getattr(c, f.name) != getattr(first, f.name)]
                raise ValueError(f"a seed batch trains one configuration; seed {c.seed} differs in {', '.join(diff)}")
        if first.update not in BATCHED_UPDATES:
            raise ValueError(f"a seed batch runs update {' or '.join(map(repr, BATCHED_UPDATES))}, "
                             f"not {first.update!r}")
        if first.env_workers:
            raise ValueError("a seed batch steps each seed's envs in its own process (env_workers = 0)")
        self.trainers: list[Trainer] = []
        self.rng: list[tuple] = []  # each seed's torch RNG states between its turns
        try:
            for config, run_dir in zip(configs, run_dirs):
                again = resume and (Path(run_dir) / "config.json").exists()
                self.trainers.append(Trainer(config, Path(run_dir), env_fn=env_fn, resume=again))
                self.rng.append(_rng_state(self.trainers[-1].device))
        except BaseException:
            for t in self.trainers:
                t.close()
            raise
        self.config = self.trainers[0].config
        self.stop_reasons: list[str | None] = [None] * len(self.trainers)
        self.agent: BatchedAgent | None = None
        self.two_threads: TwoThreads | None = None

    @contextmanager
    def _seed_rng(self, k: int):
        """Torch's global RNGs (CPU, and the GPU's for a learner there) are seed k's inside the block."""
        cpu, gpu = self.rng[k]
        torch.set_rng_state(cpu)
        if gpu is not None:
            torch.cuda.set_rng_state(gpu)
        try:
            yield
        finally:
            self.rng[k] = _rng_state(self.trainers[k].device)

    def _stack(self, alive: list[int], threads: int) -> None:
        """The batched agent of seeds ``alive`` (from their agents), with its second thread."""
        if self.two_threads is not None:
            self.two_threads.close()
            self.two_threads = None
        self.agent = BatchedAgent([self.trainers[k].agent for k in alive], self.config.lr, self.config.adam_beta1) \
            if alive else None
        if self.agent is not None and self.config.update == "simultaneous" and threads >= 2 \
                and self.trainers[0].device.type == "cpu":
            self.two_threads = TwoThreads(self.agent)

    def _update(self, alive: list[int]) -> None:
        """One batched update of seeds ``alive``: each seed's batch from its own buffer and its noise
        from its own RNG, in a single run's order; their stats into each trainer's ``last_stats``."""
        cfg, batches, critics, next_noise, pi_noise = self.config, [], [], [], []
        for k in alive:
            t = self.trainers[k]
            with self._seed_rng(k):
                batch = t.buffer.sample().to(t.device)
                crit = t.augment(batch) if t.augment is not None else batch
                act_dim = batch["action"].shape[-1]
                next_noise.append(torch.randn(crit.batch_size[0], act_dim, device=t.device))
                pi_noise.append(torch.randn(batch.batch_size[0], act_dim, device=t.device))
            batches.append(batch)
            critics.append(crit)
        reg = self.trainers[alive[0]].sym_loss
        stats = batched_sac_update(self.agent, torch.stack(batches), torch.stack(critics),
                                   (torch.stack(next_noise), torch.stack(pi_noise)), cfg.gamma, cfg.tau,
                                   cfg.target_entropy, reg, cfg.update == "simultaneous", self.two_threads)
        names = list(stats)
        values = torch.stack([stats[n] for n in names]).tolist()  # one sync for every seed's numbers
        for j, k in enumerate(alive):
            t = self.trainers[k]
            t.updates += 1
            t.last_stats = {**t.last_stats, **{n: v[j] for n, v in zip(names, values)}}

    def _pay_updates(self, alive: list[int]) -> list[int]:
        """The updates owed (the same number for every seed: one configuration, one accounting); returns
        the seeds whose losses stayed finite."""
        owed = {int(self.trainers[k].update_credit) for k in alive}
        if len(owed) != 1:
            raise RuntimeError(f"the seeds owe different numbers of updates: {sorted(owed)}")
        for _ in range(owed.pop()):
            for k in alive:
                self.trainers[k].update_credit -= 1.0
            self._update(alive)
        self.agent.write_back([self.trainers[k].agent for k in alive], actors_only=True)
        for k in alive:  # a learner on a GPU: the collector acts with a CPU copy
            t = self.trainers[k]
            if t.behaviour is not t.agent.actor:
                t.behaviour.load_state_dict(export(t.agent.actor).state_dict())
        return [k for k in alive if all(map(math.isfinite, self.trainers[k].last_stats.values()))]

    def _leave(self, k: int, reason: str, t0: list[float]) -> None:
        """Seed k stops: its full state into its agent, then a single run's end (checkpoint, policy.pt)."""
        t = self.trainers[k]
        self.stop_reasons[k] = t.stop_reason = reason
        if reason != "diverged":
            with self._seed_rng(k):
                t._cut_and_save(t0[k])
                t._finish()
        t.close()

    def run(self, progress: bool = True, callback: Callable[[int], None] | None = None) -> list[str | None]:
        """Train every seed until it stops (see :class:`Trainer.run`'s rules); returns the reasons.
        ``callback(step)`` after every collector step of the batch (the step of its first seed)."""
        cfg, trainers = self.config, self.trainers
        alive = [k for k, t in enumerate(trainers) if t.step < cfg.total_steps]
        learning_starts = max(cfg.warmup_steps, cfg.batch_size)
        threads, learner = torch.get_num_threads(), learner_threads(cfg)
        for k in alive:
            record(trainers[k].run_dir, provenance(trainers[k].step, learner, trainers[k].device.type))
        self._stack(alive, learner)
        torch.set_num_threads(learner // 2 if self.two_threads is not None else learner)
        bar = tqdm(total=cfg.total_steps * len(trainers), initial=sum(t.step for t in trainers),
                   disable=not progress, unit="step", dynamic_ncols=True,
                   desc=f"{trainers[0].meta['robot']} {cfg.symmetry} x{len(trainers)} seeds")
        t0 = [time.perf_counter()] * len(trainers)
        try:
            for k in alive:
                t = trainers[k]
                with self._seed_rng(k):
                    if t.checkpoint_path is None:
                        t._save()
                    t._restart()
            while alive:
                for k in alive:
                    self._collect(k)
                finished = {}
                for k in alive:
                    t = trainers[k]
                    batch = t.collector.step_wait()
                    t._store(batch)
                    t.step += len(t.collector)
                    finished[k] = batch.finished
                    if t.step >= learning_starts:
                        t.update_credit += cfg.utd_ratio * len(t.collector)
                bar.update(len(trainers[alive[0]].collector) * len(alive))
                finite = self._pay_updates(alive)
                if any(trainers[k].step - trainers[k].checkpoint_step >= cfg.checkpoint_interval for k in finite):
                    self.agent.write_back([trainers[k].agent for k in alive])  # the seeds checkpoint together
                stopped = {k: "diverged" for k in alive if k not in finite}
                for k in finite:
                    with self._seed_rng(k):  # a policy's export (best_policy.pt) draws from it
                        reason = self._after_step(k, finished[k], t0)
                    if reason is not None:
                        stopped[k] = reason
                if stopped:
                    self.agent.write_back([trainers[k].agent for k in alive])
                    for k, reason in stopped.items():
                        self._leave(k, reason, t0)
                    alive = [k for k in alive if k not in stopped]
                    self._stack(alive, learner)
                    lengths = [f"seed {trainers[k].config.seed}: {r}" for k, r in stopped.items()]
                    bar.set_postfix_str(", ".join(lengths), refresh=False)
                if callback is not None and alive:
                    callback(trainers[alive[0]].step)
        finally:
            bar.close()
            for k in alive:  # an exception: each seed's last checkpoint stays; close its files and envs
                trainers[k].close()
            if self.two_threads is not None:
                self.two_threads.close()
                self.two_threads = None
            torch.set_num_threads(threads)
        return self.stop_reasons

    def _collect(self, k: int) -> None:
        """Seed k's next collector step begun, its actions drawn from its own RNG streams."""
        t = self.trainers[k]
        with self._seed_rng(k):
            actions = t._next_actions()
        t.collector.step_async(actions)

    def _after_step(self, k: int, finished: list, t0: list[float]) -> str | None:
        """Seed k's logging (losses, then its ``finished`` episodes), evaluation and checkpoint after a
        collector step, in a single run's order; why it stops, or None."""
        t, cfg = self.trainers[k], self.config
        n = len(t.collector)
        if t.step % cfg.log_interval < n and t.last_stats:
            t._log({"step": t.step, **t.last_stats}, "train")
        t._log_episodes(finished)
        if cfg.eval_interval and t.step % cfg.eval_interval < n:
            row = t._evaluate(t0[k])
            if cfg.stop_eval_length and row["length"] >= cfg.stop_eval_length:
                return "reached"
        if cfg.time_limit_s and t.elapsed + time.perf_counter() - t0[k] >= cfg.time_limit_s:
            return "budget"
        if t.step >= cfg.total_steps:
            return "steps"
        if t.step - t.checkpoint_step >= cfg.checkpoint_interval:  # its full state was written back
            t0[k] = t._checkpoint(t0[k])
        return None


def train_seeds(config: SACConfig, seeds: Sequence[int], out: Path, *, resume: bool = False,
                env_fn: EnvFactory | None = None, progress: bool = True,
                callback: Callable[[int], None] | None = None) -> SeedBatch:
    """Train ``config`` for every seed in one process, seed s in ``out/seed<s>``; returns the batch."""
    configs = seed_configs(config, seeds)
    if resume:  # a seed that finished (its policy.pt written) stays finished
        configs = [c for c in configs if not (Path(out) / f"seed{c.seed}" / "policy.pt").is_file()]
        if not configs:
            raise ValueError(f"every seed in {out} has finished (policy.pt)")
    batch = SeedBatch(configs, [Path(out) / f"seed{c.seed}" for c in configs], env_fn=env_fn, resume=resume)
    batch.run(progress=progress, callback=callback)
    return batch

