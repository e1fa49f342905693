"""Soft Actor-Critic with composable symmetry mechanisms: symmetry loss, critic augmentation,
equivariant networks; exact-resume checkpoints."""
from symslip.sac.buffer import Replay
from symslip.sac.collector import EXPLORATION, Collector
from symslip.sac.checkpoint import CheckpointError, latest_checkpoint, load_checkpoint, save_checkpoint
from symslip.sac.config import SYMMETRY_MODES, SACConfig, parse_symmetry
from symslip.sac.presets import DEFAULT_PRESET, PRESETS, preset_config
from symslip.sac.symmetry import Augment, SymmetryLoss, make_networks, symmetry_error
from symslip.sac.trainer import (EVAL_SEED, Trainer, TrainingDiverged, deterministic_lengths, episode_seed,
                                 load_run_config, make_config_env, policy_from_checkpoint, train)
from symslip.sac.update import SACAgent, TwoThreads, sac_update, simultaneous_sac_update
from symslip.sac.workers import EnvWorkerError, EnvWorkers

__all__ = ["DEFAULT_PRESET", "EVAL_SEED", "PRESETS", "preset_config", "EXPLORATION", "SYMMETRY_MODES", "Augment", "Collector", "deterministic_lengths", "CheckpointError", "EnvWorkerError", "EnvWorkers", "Replay", "SACAgent", "SACConfig", "SymmetryLoss",
           "Trainer", "TrainingDiverged", "episode_seed", "latest_checkpoint", "load_checkpoint", "load_run_config",
           "make_config_env", "make_networks", "parse_symmetry", "policy_from_checkpoint", "sac_update", "save_checkpoint", "simultaneous_sac_update", "TwoThreads", "symmetry_error",
           "train"]
