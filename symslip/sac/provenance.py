"""Where a run's numbers came from: ``RUN/provenance.json`` lists the machine and software of every
start and resume of the run.

A run is bit-exact on one machine (killed and resumed, on 1 or 2 threads), not across machines:
torch and MKL pick their kernels by the CPU's instruction set, and the kernels round differently
(Bolt's first evaluation return moves in its 8th digit with ``MKL_CBWR=COMPATIBLE`` or
``ATEN_CPU_CAPABILITY=default``), after which the same seed is another draw of the run. So two runs
of one seed and commit compare bit for bit only where their entries agree on ``cpu``,
``cpu_capability``, the packages and the numeric environment variables.
"""
from __future__ import annotations

import json
import os
import platform
import subprocess
import time
from importlib import metadata
from pathlib import Path

import torch

from symslip import __version__
from symslip.sac.checkpoint import atomic_write

FILE = "provenance.json"
PACKAGES = ("torch", "numpy", "scipy", "pybullet", "pin", "escnn", "gymnasium", "torchrl", "tensordict",
            "pink-noise-rl", "example-robot-data")
NUMERIC_ENV = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "MKL_CBWR", "MKL_ENABLE_INSTRUCTIONS",
               "ATEN_CPU_CAPABILITY", "CUBLAS_WORKSPACE_CONFIG")
"""Environment variables that change which kernels run, hence the numbers."""


def cpu_model(cpuinfo: Path = Path("/proc/cpuinfo")) -> str:
    """The CPU's model name with its family and model numbers (``/proc/cpuinfo`` on Linux: a virtual
    machine may name only "AMD EPYC", whose Zen 4 and Zen 5 parts round differently), else what
    :mod:`platform` says."""
    try:
        fields: dict[str, str] = {}
        for line in cpuinfo.read_text().splitlines():
            key, _, value = line.partition(":")
            if not key.strip() and fields:
                break  # the first processor's entry is enough
            fields.setdefault(key.strip(), value.strip())
        if "model name" in fields:
            numbers = ", ".join(f"{k} {fields[k]}" for k in ("cpu family", "model") if k in fields)
            return f"{fields['model name']} ({numbers})" if numbers else fields["model name"]
    except OSError:
        pass
    return platform.processor() or platform.machine()


def git_commit(path: Path | None = None) -> dict | None:
    """{"commit", "dirty"} of the git checkout whose top folder is ``path`` (default: the one holding
    this package's source), or None where it is none (an installed copy) or git is missing; "dirty":
    tracked files differ from the commit."""
    where = Path(path or Path(__file__).resolve().parents[2])
    try:
        run = lambda *args: subprocess.run(["git", "-C", str(where), *args], capture_output=True,  # noqa: E731
                                           text=True, timeout=10, check=True).stdout.strip()
        if Path(run("rev-parse", "--show-toplevel")).resolve() != where.resolve():
            return None  # e.g. site-packages inside some other checkout
        return {"commit": run("rev-parse", "HEAD"), "dirty": bool(run("status", "--porcelain", "-uno"))}
    except (OSError, subprocess.SubprocessError):
        return None


def _version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def matmul_gflops(seconds: float = 0.3, n: int = 256) -> float:
    """This machine's speed now: one thread's float32 n×n×n matmuls per second (GFLOP/s), the default
    networks' shape. On a shared (virtual) machine it changes over time, and wall-clock with it."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        rng = torch.Generator().manual_seed(0)  # not the global generator: a run's numbers stay its own
        a, b = torch.randn(n, n, generator=rng), torch.randn(n, n, generator=rng)
        for _ in range(20):
            a @ b
        count, t0 = 0, time.perf_counter()
        while (elapsed := time.perf_counter() - t0) < seconds:
            for _ in range(20):
                a @ b
            count += 20
        return 2 * n ** 3 * count / elapsed / 1e9
    finally:
        torch.set_num_threads(threads)


def provenance(step: int, threads: int, device: str = "cpu") -> dict:
    """One start of a run: its env step, the learner's threads and device, the machine and the software,
    and the machine's state then (load average, one-thread matmul speed)."""
    entry = {
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "step": int(step), "threads": int(threads),
        "device": device, "host": platform.node(), "cpu": cpu_model(),
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
        "python": platform.python_version(), "platform": platform.platform(),
        "symslip": {"version": __version__, "git": git_commit()},  # the code run, not an install's metadata
        "packages": {name: _version(name) for name in PACKAGES},
        "env": {name: os.environ[name] for name in NUMERIC_ENV if name in os.environ},
        "load_average": round(os.getloadavg()[0], 2) if hasattr(os, "getloadavg") else None,
        "matmul_gflops": round(matmul_gflops(), 1),
    }
    if device.startswith("cuda") and torch.cuda.is_available():
        entry["gpu"] = torch.cuda.get_device_name()
    return entry


def record(run_dir: Path, entry: dict) -> list[dict]:
    """Append ``entry`` to RUN/provenance.json (written atomically); returns every entry."""
    entries = read(run_dir) + [entry]
    atomic_write(Path(run_dir) / FILE, lambda f: f.write((json.dumps(entries, indent=1) + "\n").encode()))
    return entries


def read(run_dir: Path) -> list[dict]:
    """The entries of RUN/provenance.json ([] for a run from before it existed)."""
    path = Path(run_dir) / FILE
    return json.loads(path.read_text()) if path.is_file() else []
