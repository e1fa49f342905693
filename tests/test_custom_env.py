"""A Symmetry for any env (matrices or escnn representations), the README's Pendulum example, gym ids."""
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from escnn import group as eg

from symslip import Symmetry

README = Path(__file__).resolve().parents[1] / "README.md"


def test_from_matrices_group_laws_and_mirrors():
    sym = Symmetry.from_matrices([np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, 1.0])],
                                 [-np.eye(1), np.eye(1)], ["a", "b"])
    assert sym.group.order() == 4 and sym.element_names == ["e", "a", "b", "a*b"]
    assert np.array_equal(sym.obs_matrix("a*b"), np.diag([-1.0, -1.0, -1.0]))
    x = np.random.default_rng(0).normal(size=(5, 3))
    for g in sym.elements:
        assert np.allclose(sym.obs_rep(g), sym.obs_matrix(g)) and np.allclose(sym.mirror_obs(x, g), x @ sym.obs_matrix(g).T)
        assert np.array_equal(sym.std_matrix(g), np.abs(sym.action_matrix(g)))
        assert not sym.flips_forward(g)
    assert sym.classification == {}


@pytest.mark.parametrize("obs,action,match", [
    ([np.array([[0.0, 1.0], [-1.0, 0.0]])], [-np.eye(1)], "not an involution"),
    ([np.diag([1.0, 2.0])], [-np.eye(1)], "not orthogonal"),
    ([np.diag([1.0, -1.0])], [np.array([[0.6, 0.8], [0.8, -0.6]])], "not a signed permutation"),
    ([np.diag([1.0, -1.0]), np.array([[0.0, 1.0], [1.0, 0.0]])], [-np.eye(1), np.eye(1)], "do not commute"),
    ([np.diag([1.0, -1.0])], [], "one name per generator"),
    ([np.eye(2), np.eye(3)], [np.eye(1), np.eye(1)], "same size"),
])
def test_from_matrices_rejects_non_groups(obs, action, match):
    with pytest.raises(ValueError, match=match):
        Symmetry.from_matrices(obs, action)


def test_from_representations():
    G = eg.cyclic_group(2)
    flip = G.irrep(1)
    obs = eg.directsum([G.trivial_representation, flip, flip])
    sym = Symmetry.from_representations(obs, flip)
    g = sym.elements[1]
    assert np.allclose(sym.obs_matrix(g), obs(g)) and np.allclose(sym.action_matrix(g), -np.eye(1))
    with pytest.raises(ValueError, match="different groups"):
        Symmetry.from_representations(obs, eg.cyclic_group(3).trivial_representation)
    with pytest.raises(ValueError, match="irreps of dimension > 1"):
        D3 = eg.dihedral_group(3)
        Symmetry.from_representations(D3.regular_representation, D3.regular_representation)


def test_import_symslip_registers_ids_without_pybullet():
    code = ("import sys, gymnasium as gym, symslip\n"
            "assert 'pybullet' not in sys.modules and 'symslip.envs' not in sys.modules\n"
            "assert {'symslip/Bolt-v0', 'symslip/Solo-v0'} <= set(gym.registry)\n"
            "env = gym.make('symslip/Bolt-v0'); obs, _ = env.reset(seed=0)\n"
            "assert obs.shape == (env.unwrapped.symmetry.obs_layout.size,)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]


def test_readme_pendulum_example_trains_in_every_mode(tmp_path, monkeypatch):
    """The README's custom-env example, run as written (in a scratch folder)."""
    text = README.read_text()
    code = re.search(r"<!-- custom-env-example -->\n```python\n(.*?)```", text, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    threads = torch.get_num_threads()
    scope: dict = {"__name__": "readme_example"}
    try:
        exec(compile(code, str(README), "exec"), scope)
    finally:
        torch.set_num_threads(threads)
    trained, sym = scope["trained"], scope["PENDULUM"]
    assert set(trained) == {"none", "loss", "augment", "equivariant"}
    obs = torch.as_tensor(np.random.default_rng(1).normal(size=(512, 3)), dtype=torch.float32)
    errors = {}
    for mode, trainer in trained.items():
        assert trainer.step >= 600 and (tmp_path / "runs/pendulum" / mode / "policy.pt").is_file()
        errors[mode] = scope["symmetry_error"](trainer.agent.actor, sym, obs)
    assert errors["equivariant"] < 1e-5, errors  # exact by construction
    assert errors["none"] > 1e-3, errors  # the check is sensitive: an unconstrained actor is not equivariant
    # the trained equivariant actor also maps the mirrored state to the mirrored action, as the env's symmetry says
    actor = trained["equivariant"].agent.actor
    with torch.no_grad():
        mean, _ = actor(obs)
        mirrored, _ = actor(sym.mirror_obs(obs, "flip"))
    assert torch.allclose(mirrored, -mean, atol=1e-5)
