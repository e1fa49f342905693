"""Where the collector's envs live: in the learner process (:class:`LocalEnvs`) or in worker processes
(:class:`EnvWorkers`), behind one interface: ``reset(indices, seeds)``, ``step_async(actions)`` /
``step_wait()``, ``set_task(**settings)``, ``close()``.

Workers only build, reset (with the seeds the learner sends) and step their envs, in lock-step with
the learner: one command, one reply. Actions, exploration noise, episode numbers and seeds stay in
the learner, so a collector gives the same transitions whichever holds its envs.
"""
from __future__ import annotations

import multiprocessing as mp
import signal
import traceback
from collections.abc import Callable, Sequence
from multiprocessing.connection import Connection

import gymnasium as gym
import numpy as np
import torch

Step = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""(obs float32 (N, obs_dim), reward float64 (N,), terminated (N,), truncated (N,)) of one step."""


class EnvWorkerError(RuntimeError):
    """An env failed (or its worker died) in a worker process; the message names the worker and env."""


def split_envs(n_envs: int, n_workers: int) -> list[range]:
    """Env indices per worker, in env order, sizes differing by at most one: (5, 2) → [0, 1, 2], [3, 4]."""
    if not 1 <= n_workers <= n_envs:
        raise ValueError(f"need 1 <= n_workers <= n_envs, got {n_workers} workers for {n_envs} envs")
    q, r = divmod(n_envs, n_workers)
    starts = [w * q + min(w, r) for w in range(n_workers + 1)]
    return [range(a, b) for a, b in zip(starts, starts[1:])]


class LocalEnvs:
    """The envs in this process; ``step_async`` only records the actions, ``step_wait`` steps them."""

    def __init__(self, envs: list[gym.Env]) -> None:
        if not envs:
            raise ValueError("a collector needs at least one env")
        self.envs = envs
        self.observation_space, self.action_space = envs[0].observation_space, envs[0].action_space
        self.current = 0  # the env being reset or stepped (a worker names it when it fails)
        self._actions: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.envs)

    def reset(self, indices: Sequence[int], seeds: Sequence[int]) -> np.ndarray:
        """Reset env ``indices[j]`` with seed ``seeds[j]``; their first observations, in that order."""
        obs = np.empty((len(indices), self.observation_space.shape[0]), np.float32)
        for j, (i, s) in enumerate(zip(indices, seeds)):
            self.current = i
            obs[j] = self.envs[i].reset(seed=s)[0]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> Step:
        """Step env k with ``actions[k]``; the info dicts are dropped (the collector does not use them)."""
        n, actions = len(self.envs), self._actions
        obs = np.empty((n, self.observation_space.shape[0]), np.float32)
        reward, terminated, truncated = np.empty(n), np.empty(n, bool), np.empty(n, bool)
        for k, env in enumerate(self.envs):
            self.current = k
            obs[k], reward[k], terminated[k], truncated[k], _ = env.step(actions[k])
        return obs, reward, terminated, truncated

    def set_task(self, **settings) -> None:
        """Call ``env.unwrapped.set_<name>(value)`` on every env for each setting (e.g. ``epsilon=0.9``)."""
        for k, env in enumerate(self.envs):
            self.current = k
            for name, value in settings.items():
                getattr(env.unwrapped, f"set_{name}")(value)

    def close(self) -> None:
        for env in self.envs:
            env.close()


def _work(w: int, indices: range, make_env: Callable[[], gym.Env], conn: Connection,
          inherited: list[Connection]) -> None:
    """Worker ``w``: build envs ``indices``, then answer the learner's commands until "close"."""
    # The learner stops its workers (a "close" command, or EOF on the pipe when it is gone): Ctrl-C reaches
    # the whole process group and is the learner's to handle; SIGTERM (the CLI's handler is inherited) kills.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    for c in inherited:  # the learner's pipe ends, copied by fork: closed, so a dead learner means EOF here
        c.close()
    torch.set_num_threads(1)  # one core per worker; torch ops (if an env has any) run inline, not in an OpenMP pool
    envs: list[gym.Env] = []
    local, what = None, "construction"
    try:
        for _ in indices:
            envs.append(make_env())
        local = LocalEnvs(envs)
        conn.send(("ok", (local.observation_space, local.action_space)))
        while True:
            cmd, data, task = conn.recv()
            if cmd == "close":
                break
            if task:
                what = "set_task"
                local.set_task(**task)
            what = cmd
            if cmd == "step":
                local.step_async(data)
                out = local.step_wait()
            else:  # "reset": env indices (global) and seeds
                out = local.reset([i - indices.start for i in data[0]], data[1])
            conn.send(("ok", out))
    except EOFError:  # the learner is gone
        pass
    except Exception as exc:  # noqa: BLE001  (any env error goes back to the learner, named)
        try:
            i = indices.start + (local.current if local is not None else len(envs))
            conn.send(("error", f"env worker {w} failed in {what} of env {i}: {type(exc).__name__}: {exc}\n"
                                f"worker traceback:\n{traceback.format_exc()}"))
        except OSError:
            pass
    finally:
        for env in envs:
            env.close()
        conn.close()


class EnvWorkers:
    """``n_envs`` envs ``make_env()`` in ``n_workers`` processes (:func:`split_envs`), stepped in lock-step.

    The processes are forked, deliberately: ``spawn`` and ``forkserver`` pickle the process target's
    arguments, and env factories are often closures or lambdas (the tests' toy env is); a forked
    child simply has them. So env workers need a platform with ``fork`` (Linux). Create them before
    the learner starts threads (a forked child has only the forking thread, and any lock another
    thread held stays locked there); the children never touch the learner's objects.
    """

    def __init__(self, make_env: Callable[[], gym.Env], n_envs: int, n_workers: int) -> None:
        self.slices = split_envs(n_envs, n_workers)
        self.owner = np.repeat(np.arange(n_workers), [len(s) for s in self.slices])  # env index -> worker
        self.conns: list[Connection] = []
        self.procs: list[mp.process.BaseProcess] = []
        self._task: list[dict] = [{} for _ in range(n_workers)]  # task settings sent with each worker's next command
        self._closed = False
        ctx = mp.get_context("fork")
        try:
            for w, indices in enumerate(self.slices):
                conn, child = ctx.Pipe()
                self.conns.append(conn)
                proc = ctx.Process(target=_work, args=(w, indices, make_env, child, list(self.conns)),
                                   name=f"symslip-env-worker-{w}", daemon=True)
                proc.start()
                child.close()
                self.procs.append(proc)
            self.observation_space, self.action_space = self._gather(range(n_workers))[0]
        except BaseException:
            self.close()
            raise

    def __len__(self) -> int:
        return len(self.owner)

    def _died(self, w: int) -> EnvWorkerError:
        self.procs[w].join(timeout=1.0)
        s = self.slices[w]
        return EnvWorkerError(f"env worker {w} (envs {s.start}-{s.stop - 1}) died "
                              f"(exit code {self.procs[w].exitcode})")

    def _send(self, w: int, cmd: str, data: object) -> None:
        try:
            self.conns[w].send((cmd, data, self._task[w]))
        except OSError:
            raise self._died(w) from None
        self._task[w] = {}

    def _gather(self, workers: Sequence[int]) -> list:
        """The replies of ``workers``, in order, after all have answered; EnvWorkerError naming the
        failed env(s) if any worker failed or died."""
        replies, errors = [], []
        for w in workers:
            try:
                status, payload = self.conns[w].recv()
            except (EOFError, OSError):
                status, payload = "error", str(self._died(w))
            (errors if status == "error" else replies).append(payload)
        if errors:
            raise EnvWorkerError("\n".join(errors))
        return replies

    def reset(self, indices: Sequence[int], seeds: Sequence[int]) -> np.ndarray:
        """Reset env ``indices[j]`` with seed ``seeds[j]`` (one message per worker concerned); their
        first observations, in that order."""
        indices, seeds = np.asarray(indices), np.asarray(seeds)
        owner = self.owner[indices]
        busy = list(dict.fromkeys(owner.tolist()))
        for w in busy:
            self._send(w, "reset", (indices[owner == w].tolist(), seeds[owner == w].tolist()))
        obs = np.empty((len(indices), self.observation_space.shape[0]), np.float32)
        for w, rows in zip(busy, self._gather(busy)):
            obs[owner == w] = rows
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Send each worker its envs' actions; they step while the learner goes on."""
        for w, s in enumerate(self.slices):
            self._send(w, "step", actions[s.start:s.stop])

    def step_wait(self) -> Step:
        """The step sent by :meth:`step_async`, all envs in env order."""
        return tuple(np.concatenate(part) for part in zip(*self._gather(range(len(self.slices)))))

    def set_task(self, **settings) -> None:
        """Every worker applies ``settings`` to its envs (as :meth:`LocalEnvs.set_task`) before its next command."""
        self._task = [{**t, **settings} for t in self._task]

    def close(self) -> None:
        """Stop the workers (they close their envs); safe to call twice and after a failure."""
        if self._closed:
            return
        self._closed = True
        for conn in self.conns:
            try:
                conn.send(("close", None, None))
            except OSError:
                pass
        for proc in self.procs:
            proc.join(timeout=10.0)
            if proc.is_alive():  # e.g. stuck in an env call
                proc.kill()
                proc.join()
        for conn in self.conns:
            conn.close()
