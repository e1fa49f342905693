"""The training loop: collect, update, log, checkpoint at episode ends, resume bit-exactly.

Run folder::

    config.json      resolved SACConfig (target entropy, env epsilon filled in)
    metrics.csv      per-episode rows (step, episode, return, length) and every
                     ``log_interval`` steps a loss row (q_loss, actor_loss, sym_loss, alpha_loss, alpha, entropy)
    tb/              TensorBoard events of the same scalars
    checkpoints/     the latest checkpoint and a ``latest`` pointer (atomic)
    policy.pt        the final actor, also exported to a plain MLPActor (``plain_actor``)
    curves.png       return and episode length against env steps

Exact resume: checkpoints are taken only right after an episode reset, episode k is reset with
a seed derived from (seed, k), and every RNG, optimizer and the replay buffer are saved, so a
run killed at any point and resumed ends with bit-identical parameters and metrics.
"""
from __future__ import annotations

import csv
import dataclasses
import math
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from tqdm import tqdm

from symslip.nets import export
from symslip.sac.buffer import Replay
from symslip.sac.checkpoint import CheckpointError, check_compatible, latest_checkpoint, load_checkpoint, save_checkpoint
from symslip.sac.config import SACConfig
from symslip.sac.symmetry import Augment, SymmetryLoss, make_networks
from symslip.sac.update import SACAgent, sac_update

EnvFactory = Callable[..., gym.Env]
"""``env_fn(config, render_mode=None) -> gym.Env``; the trainer passes only the config."""
METRICS = ["step", "episode", "return", "length", "q_loss", "actor_loss", "sym_loss", "alpha_loss", "alpha", "entropy"]


class TrainingDiverged(RuntimeError):
    """A loss became NaN or infinite; the last good checkpoint is left untouched."""


def make_config_env(config: SACConfig, render_mode: str | None = None) -> gym.Env:
    """The symslip locomotion env that ``config`` describes."""
    from symslip.envs import make_env

    return make_env(config.robot, speed=config.speed, bound=config.bound, epsilon=config.epsilon,
                    max_episode_steps=config.max_episode_steps, render_mode=render_mode, **config.env_kwargs)


def episode_seed(seed: int, episode: int) -> int:
    """The reset seed of episode ``episode`` of a run seeded ``seed``."""
    return int(np.random.SeedSequence([seed, episode]).generate_state(1)[0])


def run_meta(env: gym.Env, config: SACConfig) -> dict:
    """What a checkpoint must agree on with the run that loads it."""
    sym = env.unwrapped.symmetry
    robot = getattr(env.unwrapped, "robot", None)
    return {"robot": robot.name if robot is not None else config.robot, "obs_dim": sym.obs_layout.size,
            "act_dim": sym.action_layout.size, "equivariant": "equivariant" in config.modes,
            "hidden": list(config.hidden)}


class Trainer:
    """Symmetric SAC on ``env_fn(config)`` (default: :func:`make_config_env`), writing to ``run_dir``.

    The env must expose ``env.unwrapped.symmetry`` (a :class:`symslip.Symmetry`) and act in [−1, 1]^n.
    ``resume=True`` continues from the run folder's latest checkpoint.
    """

    def __init__(self, config: SACConfig, run_dir: Path, env_fn: EnvFactory | None = None,
                 resume: bool = False) -> None:
        self.config, self.run_dir = dataclasses.replace(config), Path(run_dir)  # resolved below, caller's kept
        if not resume and (self.run_dir / "config.json").exists():
            raise ValueError(f"{self.run_dir} already holds a run; resume it (--resume {self.run_dir}) "
                             f"or choose another output folder")
        self.env = (env_fn or make_config_env)(self.config)
        try:
            self._setup(resume)
        except BaseException:
            self.env.close()
            raise

    def _setup(self, resume: bool) -> None:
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

        modes = config.modes
        torch.manual_seed(config.seed)
        self.agent = SACAgent(*make_networks(self.symmetry, "equivariant" in modes, config.hidden),
                              lr=config.lr, init_alpha=config.init_alpha)
        self.augment = Augment(self.symmetry) if "augment" in modes else None
        self.sym_loss = SymmetryLoss(self.symmetry, config.sym_loss_weight) if "loss" in modes else None
        self.buffer = Replay(config.buffer_size, config.batch_size, seed=config.seed + 1)
        self.np_rng = np.random.default_rng(config.seed)
        self.step = self.episode = self.updates = self.checkpoint_step = 0
        self.update_credit = 0.0
        self.last_stats: dict[str, float] = {}
        self.checkpoint_path: Path | None = None

        metrics = self.run_dir / "metrics.csv"
        if resume:
            self._restore(metrics)
        else:
            self.run_dir.mkdir(parents=True, exist_ok=True)
            metrics.write_text(",".join(METRICS) + "\n")
        config.save(self.run_dir / "config.json")
        self._metrics_file = open(metrics, "a", newline="")
        self._metrics = csv.writer(self._metrics_file)
        from torch.utils.tensorboard import SummaryWriter

        self.tb = SummaryWriter(str(self.run_dir / "tb"), purge_step=self.step if resume else None)

    def _restore(self, metrics: Path) -> None:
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
        for key in ("step", "episode", "updates", "update_credit", "last_stats"):
            setattr(self, key, state[key])
        self.checkpoint_step, self.checkpoint_path = self.step, path
        with open(metrics, "r+b") as f:  # drop rows logged after the checkpoint; they will be rewritten
            f.truncate(state["metrics_bytes"])

    def _save(self) -> None:
        self._metrics_file.flush()
        self.tb.flush()
        state = {"meta": self.meta, "config": self.config.to_dict(), "agent": self.agent.state_dict(), "optim": self.agent.optim_state_dict(),
                 "buffer": self.buffer.state_dict(), "torch_rng": torch.get_rng_state(),
                 "numpy_rng": self.np_rng.bit_generator.state, "step": self.step, "episode": self.episode,
                 "updates": self.updates, "update_credit": self.update_credit, "last_stats": self.last_stats,
                 "metrics_bytes": self._metrics_file.tell()}
        self.checkpoint_path = save_checkpoint(self.run_dir, state, self.step)
        self.checkpoint_step = self.step

    def _log(self, row: dict, prefix: str) -> None:
        self._metrics.writerow([row.get(k, "") for k in METRICS])
        self._metrics_file.flush()
        for k, v in row.items():
            if k not in ("step", "episode"):
                self.tb.add_scalar(f"{prefix}/{k}", v, self.step)

    def _update(self) -> None:
        cfg = self.config
        stats = sac_update(self.agent, self.buffer.sample(), cfg.gamma, cfg.tau, cfg.target_entropy,
                           self.augment, self.sym_loss)
        self.updates += 1
        self.last_stats = {k: v.item() for k, v in stats.items()}
        if not all(map(math.isfinite, self.last_stats.values())):
            where = (f"last good checkpoint: {self.checkpoint_path} (step {self.checkpoint_step})"
                     if self.checkpoint_path else "no checkpoint had been written")
            raise TrainingDiverged(f"non-finite loss at step {self.step} (update {self.updates}): "
                                   f"{self.last_stats}; training stopped, {where}")

    def _reset(self) -> np.ndarray:
        return self.env.reset(seed=episode_seed(self.config.seed, self.episode))[0]

    def run(self, progress: bool = True, callback: Callable[[int], None] | None = None) -> SACAgent:
        """Train until ``config.total_steps`` env steps; ``callback(step)`` after every step."""
        cfg, agent = self.config, self.agent
        learning_starts = max(cfg.warmup_steps, cfg.batch_size)
        obs = self._reset()
        if self.checkpoint_path is None:
            self._save()
        ep_return, ep_len = 0.0, 0
        bar = tqdm(total=cfg.total_steps, initial=self.step, disable=not progress, unit="step",
                   dynamic_ncols=True, desc=f"{self.meta['robot']} {cfg.symmetry}")
        try:
            while self.step < cfg.total_steps:
                if self.step < cfg.warmup_steps:
                    action = self.np_rng.uniform(-1.0, 1.0, self.meta["act_dim"]).astype(np.float32)
                else:
                    action = agent.act(torch.as_tensor(obs, dtype=torch.float32)).numpy()
                next_obs, reward, terminated, truncated, _ = self.env.step(action)
                self.buffer.add(obs, action, reward, next_obs, terminated)
                obs, ep_return, ep_len = next_obs, ep_return + float(reward), ep_len + 1
                self.step += 1
                bar.update()
                if self.step >= learning_starts:
                    self.update_credit += cfg.utd_ratio
                    while self.update_credit >= 1.0:
                        self.update_credit -= 1.0
                        self._update()
                if self.step % cfg.log_interval == 0 and self.last_stats:
                    self._log({"step": self.step, **self.last_stats}, "train")
                if terminated or truncated:
                    self._log({"step": self.step, "episode": self.episode, "return": ep_return, "length": ep_len},
                              "episode")
                    bar.set_postfix(ep=self.episode, ret=f"{ep_return:.1f}", len=ep_len, refresh=False)
                    self.episode += 1
                    obs, ep_return, ep_len = self._reset(), 0.0, 0
                    if self.step - self.checkpoint_step >= cfg.checkpoint_interval:
                        self._save()
                if callback is not None:
                    callback(self.step)
            self._finish()
        finally:
            bar.close()
            self.close()
        return agent

    def _finish(self) -> None:
        torch.save({"meta": self.meta, "config": self.config.to_dict(), "step": self.step,
                    "actor": self.agent.actor.state_dict(), "plain_actor": export(self.agent.actor).state_dict()},
                   self.run_dir / "policy.pt")
        from symslip.analysis.curves import plot_curves

        plot_curves(self.run_dir / "metrics.csv", self.run_dir / "curves.png")

    def close(self) -> None:
        self._metrics_file.close()
        self.tb.close()
        self.env.close()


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
