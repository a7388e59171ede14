"""The arm planner against Pinocchio on config/hoap3.urdf: tool poses, the arms' LOCAL_WORLD_ALIGNED Jacobians and
Yoshikawa manipulability over the task rows the planner uses (position; position plus the approach axis), and the
strategy ranking (best arm = higher manipulability, recomputed from Pinocchio's Jacobian at the planned posture).

The Rust side runs as the example binary `arm_probe` (built in release by tests/run_all.sh).
"""
import json
import subprocess

import numpy as np
import pytest

from conftest import BIN_DIR, CONFIG

import pinocchio as pin  # noqa: E402  (a broken install fails the run, it does not skip the cross-checks)

URDF = CONFIG / "hoap3.urdf"
POSTURES = 400


@pytest.fixture(scope="module")
def probe():
    path = BIN_DIR / "examples" / "arm_probe"
    if not path.exists():
        raise FileNotFoundError(f"{path} is missing: build it with `cargo build --release -p arm_planner --examples`")
    done = subprocess.run([str(path), str(POSTURES)], capture_output=True, timeout=300)
    assert done.returncode == 0, done.stderr.decode(errors="replace")
    return json.loads(done.stdout)


class Arms:
    """Pinocchio's model of the URDF, evaluated with only the arm joints set (waist and the rest at zero)."""

    def __init__(self):
        self.model = pin.buildModelFromUrdf(str(URDF))
        self.data = self.model.createData()

    def jacobian(self, joints, q, frame):
        qp = pin.neutral(self.model)
        for name, v in zip(joints, q):
            qp[self.model.joints[self.model.getJointId(name)].idx_q] = v
        pin.forwardKinematics(self.model, self.data, qp)
        pin.updateFramePlacements(self.model, self.data)
        fid = self.model.getFrameId(frame, pin.BODY)
        full = pin.computeFrameJacobian(self.model, self.data, qp, fid, pin.LOCAL_WORLD_ALIGNED)
        cols = [self.model.joints[self.model.getJointId(n)].idx_v for n in joints]
        return self.data.oMf[fid], full[:, cols]


def task_manipulability(jac, rotation, approach_axis_tool, with_axis):
    """sqrt(det(J J^T)) over the position rows, plus (with_axis) the angular rows projected on two unit vectors
    perpendicular to the current approach axis, computed here from scratch (SVD basis of the plane)."""
    rows = [jac[:3, :]]
    if with_axis:
        a = rotation @ np.asarray(approach_axis_tool, dtype=float)
        a /= np.linalg.norm(a)
        # Any orthonormal basis of the plane perpendicular to a gives the same |det|.
        _, _, vt = np.linalg.svd(a.reshape(1, 3))
        basis = vt[1:3, :]
        rows.append(basis @ jac[3:, :])
    j = np.vstack(rows)
    return float(np.sqrt(max(np.linalg.det(j @ j.T), 0.0)))


def test_tool_pose_and_jacobian_match_pinocchio(probe):
    arms = Arms()
    for p in probe["postures"]:
        placement, jac = arms.jacobian(p["joints"], p["q"], p["tool_frame"])
        assert np.allclose(placement.translation, p["position"], atol=1e-9)
        x, y, z, w = p["quaternion_xyzw"]
        rot = pin.Quaternion(w, x, y, z).toRotationMatrix()
        assert np.allclose(placement.rotation, rot, atol=1e-9)
        assert np.allclose(jac, np.asarray(p["jacobian_rows"]), atol=1e-9)


def test_manipulability_matches_pinocchio_jacobians(probe):
    arms = Arms()
    axis = probe["approach_axis_tool"]
    nonzero = 0
    for p in probe["postures"]:
        placement, jac = arms.jacobian(p["joints"], p["q"], p["tool_frame"])
        w_pos = task_manipulability(jac, placement.rotation, axis, with_axis=False)
        w_axis = task_manipulability(jac, placement.rotation, axis, with_axis=True)
        assert p["w_position"] == pytest.approx(w_pos, rel=1e-7, abs=1e-12)
        assert p["w_position_axis"] == pytest.approx(w_axis, rel=1e-7, abs=1e-12)
        nonzero += w_axis > 1e-6
    # The comparison means something only if most postures are away from singularities.
    assert nonzero > 0.9 * len(probe["postures"])


def test_full_pose_task_of_a_five_joint_arm_is_singular(probe):
    arms = Arms()
    p = probe["postures"][0]
    _, jac = arms.jacobian(p["joints"], p["q"], p["tool_frame"])
    assert abs(np.linalg.det(jac @ jac.T)) < 1e-12


def test_strategies_are_ranked_by_pinocchio_manipulability(probe):
    arms = Arms()
    axis = probe["approach_axis_tool"]
    ranked_some = False
    both = False
    for r in probe["rankings"]:
        if "strategies" not in r:
            continue
        ranked_some = True
        scores = []
        for s in r["strategies"]:
            prefix = "l" if s["side"] == "left" else "r"
            joints = [f"{prefix}_{j}" for j in ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist")]
            placement, jac = arms.jacobian(joints, s["contact_q"], f"{prefix}_grasp")
            # The planned contact posture really puts the grasp point on the object.
            assert np.linalg.norm(placement.translation - np.asarray(r["object"])) < 1e-3
            w = task_manipulability(jac, placement.rotation, axis, with_axis=True)
            assert s["manipulability"] == pytest.approx(w, rel=1e-7)
            scores.append(w)
        assert scores == sorted(scores, reverse=True), "best strategy first"
        both |= len(scores) == 2
    assert ranked_some and both, probe["rankings"]
