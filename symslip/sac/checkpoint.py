"""Atomic checkpoints in ``RUN/checkpoints/``: the latest file plus a ``latest`` pointer naming it."""
from __future__ import annotations

import os
from pathlib import Path

import torch

POINTER = "latest"


class CheckpointError(ValueError):
    """A checkpoint is missing, unreadable or belongs to another robot / architecture."""


def atomic_write(path: Path, write) -> None:
    """Write ``path`` through ``write(binary file)`` into a temporary file, then rename it into place:
    a kill at any moment leaves the old file or the new one, never a part."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        write(f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def save_checkpoint(run_dir: Path, state: dict, step: int) -> Path:
    """Write ``state`` as checkpoints/step_<step>.pt (tmp file + os.replace), repoint ``latest``,
    then delete older checkpoints. A kill at any moment leaves the pointer on a complete file."""
    folder = Path(run_dir) / "checkpoints"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"step_{step:010d}.pt"
    atomic_write(path, lambda f: torch.save(state, f))
    atomic_write(folder / POINTER, lambda f: f.write(path.name.encode()))
    for old in folder.glob("step_*.pt"):
        if old != path:
            old.unlink()
    return path


def save_policy(path: Path, meta: dict, config: dict, step: int, actor: torch.nn.Module, **extra) -> Path:
    """Write a policy.pt (atomically): the actor, and its export to a plain MLPActor (``plain_actor``);
    ``extra`` entries (e.g. the evaluation that made it the best so far) are stored beside them."""
    from symslip.nets import export

    state = {"meta": meta, "config": config, "step": step, "actor": actor.state_dict(),
             "plain_actor": export(actor).cpu().state_dict(), **extra}
    atomic_write(Path(path), lambda f: torch.save(state, f))
    return Path(path)


def latest_checkpoint(run_dir: Path) -> Path | None:
    """The checkpoint the ``latest`` pointer names, or None when the run has none yet."""
    pointer = Path(run_dir) / "checkpoints" / POINTER
    if not pointer.is_file():
        return None
    path = pointer.parent / pointer.read_text().strip()
    if not path.is_file():
        raise CheckpointError(f"{pointer} names {path.name}, which does not exist")
    return path


def load_checkpoint(path: Path) -> dict:
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001  (any unreadable file gets the same clear message)
        raise CheckpointError(f"cannot read checkpoint {path}: {exc}") from exc


def check_compatible(meta: dict, expected: dict, path: Path) -> None:
    """CheckpointError when the checkpoint's robot, dimensions or networks differ from ``expected``."""
    def describe(m: dict) -> str:
        return f"robot {m['robot']!r} (obs {m['obs_dim']}, action {m['act_dim']})"

    if any(meta.get(k) != expected[k] for k in ("robot", "obs_dim", "act_dim")):
        raise CheckpointError(f"checkpoint {path} is from {describe(meta)}, but this run is {describe(expected)}")
    for key, old in (("equivariant", None), ("hidden", None), ("critic_norm", "none"), ("targets", True)):
        if meta.get(key, old) != expected.get(key, old):  # older checkpoints: no critic_norm, with targets
            raise CheckpointError(f"checkpoint {path} has {key}={meta.get(key, old)!r}, but this run has "
                                  f"{key}={expected.get(key, old)!r}")
