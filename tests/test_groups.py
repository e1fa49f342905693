"""Property tests for robots, derived reflection groups and their representations."""
import json
import re

import numpy as np
import pinocchio as pin
import pytest
import torch

from symslip.cli import main as cli
from symslip.groups import analyse_robot, find_reflections, mirror_state, robot_symmetry
from symslip.robots import RobotError, load_robot, robot_from_urdf

ROBOTS = ["bolt", "solo"]


@pytest.fixture(scope="module", params=ROBOTS)
def sym(request):
    return robot_symmetry(load_robot(request.param))


def test_robot_cards_load_with_urdf_mass():
    bolt, solo = load_robot("bolt"), load_robot("solo")
    assert bolt.n_joints == 6 and solo.n_joints == 8
    assert bolt.mass == pytest.approx(1.25, abs=0.01) and solo.mass == pytest.approx(2.18, abs=0.01)
    assert bolt.r0 == 0.35 and bolt.n_stance_legs == 1 and solo.n_stance_legs == 2
    assert bolt.urdf_path.is_file() and "example-robot-data" in str(bolt.urdf_path)
    assert np.all(bolt.limits.torque == 2.7) and np.allclose(bolt.limits.velocity, 4 * np.pi)


def test_bad_robot_inputs(tmp_path):
    with pytest.raises(RobotError, match="known robots: .*bolt.*solo"):
        load_robot("wheelbarrow")
    with pytest.raises(RobotError, match=re.escape(str(tmp_path / "none.yaml"))):
        load_robot(tmp_path / "none.yaml")
    card = tmp_path / "card.yaml"
    card.write_text("name: x\nurdf: missing/robot.urdf\nfeet: []\nr0: 0.3\nn_stance_legs: 1\n")
    with pytest.raises(RobotError, match="missing/robot.urdf"):
        load_robot(card)


def test_expected_groups_and_bolt_generator():
    bolt = analyse_robot(load_robot("bolt"))
    assert bolt.group.order == 2 and [r.name for r in bolt.accepted] == ["sagittal"]
    sag = bolt.accepted[0]
    assert sag.perm.tolist() == [3, 4, 5, 0, 1, 2] and sag.sign.tolist() == [-1, 1, 1, -1, 1, 1]
    # Bolt's front/back candidate matches joint placements but not link geometry.
    (rej,) = bolt.rejected
    assert rej.name == "transversal" and rej.residual > 5e-2 and "do not mirror" in rej.reason
    assert rej.stage == "dynamic" and "link 'F" in rej.reason
    solo = analyse_robot(load_robot("solo"))
    assert solo.group.order == 4 and {r.name for r in solo.accepted} == {"sagittal", "transversal"}


def test_cli_symmetry_json(capsys):
    assert cli(["symmetry", "bolt", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["group"] == "C2"
    assert out["generators"]["sagittal"]["perm"] == [3, 4, 5, 0, 1, 2]
    assert out["generators"]["sagittal"]["sign"] == [-1, 1, 1, -1, 1, 1]
    assert out["generators"]["sagittal"]["feet_perm"] == [1, 0]
    assert "transversal" in out["rejected"]
    assert cli(["symmetry", "solo", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["group"] == "K4"
    assert cli(["symmetry", "nosuchrobot"]) == 2
    assert "known robots" in capsys.readouterr().err


def test_asymmetric_urdf_gives_trivial_group(tmp_path, capsys):
    text = load_robot("bolt").urdf_path.read_text()
    # Move the right hip sideways: no joint has a mirror partner any more.
    broken = text.replace('xyz="0.0 -0.0636 0"', 'xyz="0.01 -0.07 0"', 1)
    assert broken != text
    path = tmp_path / "lopsided.urdf"
    path.write_text(broken)
    rs = analyse_robot(robot_from_urdf(path))
    assert rs.group.order == 1 and len(rs.rejected) == 2
    assert all("no mirror partner" in r.reason for r in rs.rejected)
    assert cli(["symmetry", "--urdf", str(path)]) == 0
    assert "trivial" in capsys.readouterr().out


def test_group_laws(sym):
    rg = sym.reflections
    els = sym.elements
    assert els[0] == sym.group.identity and len(els) == sym.group.order()
    for lay in (sym.obs_layout, sym.action_layout, sym.std_layout):
        mats = [lay.matrix(g) for g in els]
        assert np.array_equal(mats[0], np.eye(lay.size))
        for g, M in zip(els, mats):
            assert np.allclose(M @ M.T, np.eye(lay.size), atol=0)  # orthogonal
            assert np.allclose(M @ M, np.eye(lay.size), atol=0)  # involution
            for h, N in zip(els, mats):
                gh = g @ h
                assert gh in els  # closure
                assert np.allclose(lay.matrix(rg.index(gh)), M @ N, atol=0)  # homomorphism


def test_escnn_representation_reproduces_matrices(sym):
    """Q (⊕ ψ(g)) Qᵀ from escnn's irreps/change of basis equals the signed-permutation matrices."""
    G = sym.group
    for lay in (sym.obs_layout, sym.action_layout, sym.std_layout):
        for field in lay.fields:
            rep = field.rep
            Q = rep.change_of_basis
            for g in sym.elements:
                D = np.diag([G.irrep(*i)(g)[0, 0] for i in rep.irreps])
                M = field.rep(g)
                assert np.abs(Q @ D @ Q.T - M).max() < 1e-12
                assert set(np.unique(M)) <= {-1.0, 0.0, 1.0}
        for g in sym.elements:  # whole-vector escnn direct sum
            assert np.abs(lay.representation(g) - lay.matrix(g)).max() < 1e-12
    for g in sym.elements:
        assert np.array_equal(sym.std_matrix(g), np.abs(sym.action_matrix(g)))


def test_mirror_obs_involution_numpy_and_torch(sym):
    rng = np.random.default_rng(0)
    x = rng.normal(size=(7, sym.obs_layout.size))
    xt = torch.as_tensor(x, dtype=torch.float32)
    for g in sym.elements:
        y = sym.mirror_obs(x, g)
        assert np.allclose(y, x @ sym.obs_matrix(g).T)
        assert np.array_equal(sym.mirror_obs(y, g), x)
        assert torch.allclose(sym.mirror_obs(xt, g), torch.as_tensor(y, dtype=torch.float32))
    with pytest.raises(ValueError, match="last dimension"):
        sym.mirror_obs(x[:, :-1], 0)


@pytest.mark.parametrize("name", ROBOTS)
def test_mirrored_kinematics_com_and_momentum(name):
    robot = load_robot(name)
    rs = analyse_robot(robot)
    model = robot.model
    d, dm = model.createData(), model.createData()
    rng = np.random.default_rng(1)
    parts = rs.parts
    for g in rs.group.elements[1:]:
        R = rs.group.base_matrix(g)
        perm, sign = rs.group.joint_map(g, robot.n_joints)
        feet = rs.group.feet_map(g, len(robot.feet))
        for _ in range(10):
            q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
            q[7:] = rng.uniform(-np.pi, np.pi, model.nq - 7)
            v = rng.normal(size=model.nv)
            qm, vm = mirror_state(model, R, perm, sign, q, v)
            for dd, qq, vv in ((d, q, v), (dm, qm, vm)):
                pin.forwardKinematics(model, dd, qq, vv)
                pin.updateFramePlacements(model, dd)
                pin.centerOfMass(model, dd, qq, vv)
                pin.computeCentroidalMomentum(model, dd, qq, vv)
            for i, f in enumerate(robot.foot_frame_ids):
                fm = robot.foot_frame_ids[feet[i]]
                assert np.allclose(R @ d.oMf[f].translation, dm.oMf[fm].translation, atol=1e-4)
            for j in range(2, model.njoints):
                assert np.allclose(R @ d.oMi[j].translation, dm.oMi[int(perm[j - 2]) + 2].translation, atol=1e-9)
            assert np.allclose(R @ d.com[0], dm.com[0], atol=1e-4)
            # Base-frame momentum obeys the "momentum" representation.
            RB, RBm = d.oMi[1].rotation, dm.oMi[1].rotation
            hB = np.r_[RB.T @ d.hg.linear, RB.T @ d.hg.angular]
            hBm = np.r_[RBm.T @ dm.hg.linear, RBm.T @ dm.hg.angular]
            assert np.allclose(parts.momentum(g) @ hB, hBm, atol=2e-3 * max(1, np.linalg.norm(hB)))
            r6 = RB[:, :2].T.ravel()
            assert np.allclose(parts.rotation6d(g) @ r6, RBm[:, :2].T.ravel(), atol=1e-12)


def test_verification_residuals_small_for_accepted():
    for name in ROBOTS:
        accepted, _ = find_reflections(load_robot(name))
        for r in accepted:
            assert r.residual < 1e-3
            assert r.residuals["frames"] < 1e-12  # kinematics is exact; mass data carry CAD noise


def test_other_floating_base_urdf_with_sensor_frames():
    """ANYmal C (not a card): its IMU/adapter frames do not block the analysis; its CAD mass asymmetries
    make both reflections approximate (kinematics exact), so strict mode leaves the trivial group."""
    from symslip.robots import example_robot_data_dir

    urdf = example_robot_data_dir() / "anymal_c_simple_description/urdf/anymal.urdf"
    robot = robot_from_urdf(urdf)
    strict = analyse_robot(robot, strict=True)
    assert strict.group.order == 1
    assert all(r.stage == "strict" and r.classification == "approximate" and r.residual > 1e-3 for r in strict.rejected)
    default = analyse_robot(robot)
    assert default.classification == {"sagittal": "approximate", "transversal": "approximate"}
    assert default.group.order == 4
    assert all(r.residuals["frames"] < 1e-9 and r.residuals["limits"] == 0 for r in default.accepted)
