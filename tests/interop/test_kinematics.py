"""The project's kinematics against Pinocchio on config/hoap3.urdf: poses of every frame, frame Jacobians
(LOCAL_WORLD_ALIGNED), centre of mass and its Jacobian, total mass and joint limits, for 1000+ random in-limit
configurations, all within 1e-9.

The Rust side runs as the example binary `kinematics_probe` (built in release by tests/run_all.sh). Joints are
matched by name: Pinocchio orders them by tree, the project by the canonical list.
"""
import json
import subprocess

import numpy as np
import pytest

from conftest import BIN_DIR, CONFIG

import pinocchio as pin  # noqa: E402  (a broken install fails the run, it does not skip the cross-checks)

URDF = CONFIG / "hoap3.urdf"
TOL = 1e-9
RANDOM_CONFIGURATIONS = 1000


def probe_path():
    path = BIN_DIR / "examples" / "kinematics_probe"
    if not path.exists():
        raise FileNotFoundError(f"{path} is missing: build it with `cargo build --release -p hoap3_kinematics --examples`")
    return path


def run_probe(joint_names, configurations, urdf_path=URDF):
    request = {"urdf_path": str(urdf_path), "joint_names": list(joint_names),
               "configurations": [list(map(float, q)) for q in configurations]}
    done = subprocess.run([str(probe_path())], input=json.dumps(request).encode(), capture_output=True, timeout=300)
    assert done.returncode == 0, done.stderr.decode(errors="replace")
    return json.loads(done.stdout)


class Reference:
    """Pinocchio models of the same URDF: fixed base for poses and Jacobians, and a free-flyer copy at the
    identity for the centre of mass (with a fixed base Pinocchio leaves the root link's mass out of it)."""

    def __init__(self, urdf=URDF):
        self.model = pin.buildModelFromUrdf(str(urdf))
        self.data = self.model.createData()
        self.ff_model = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
        self.ff_data = self.ff_model.createData()
        self.joint_names = list(self.model.names)[1:]
        self.idx_q = {n: self.model.joints[self.model.getJointId(n)].idx_q for n in self.joint_names}
        self.idx_v = {n: self.model.joints[self.model.getJointId(n)].idx_v for n in self.joint_names}
        self.ff_idx_v = {n: self.ff_model.joints[self.ff_model.getJointId(n)].idx_v for n in self.joint_names}

    def q(self, names, values):
        q = pin.neutral(self.model)
        for n, v in zip(names, values):
            q[self.idx_q[n]] = v
        return q

    def frame_id(self, name):
        assert self.model.existFrame(name, pin.BODY), f"Pinocchio has no body frame {name}"
        return self.model.getFrameId(name, pin.BODY)


def random_configurations(ref, names, count, seed):
    rng = np.random.default_rng(seed)
    lower = np.array([ref.model.lowerPositionLimit[ref.idx_q[n]] for n in names])
    upper = np.array([ref.model.upperPositionLimit[ref.idx_q[n]] for n in names])
    qs = [np.zeros(len(names)), lower, upper]
    qs += [rng.uniform(lower, upper) for _ in range(count)]
    return qs


@pytest.fixture(scope="module")
def ref():
    return Reference()


@pytest.fixture(scope="module")
def comparison(ref):
    names = ref.joint_names[::-1]  # any order other than Pinocchio's; the probe maps by name
    qs = random_configurations(ref, names, RANDOM_CONFIGURATIONS, seed=20240611)
    return names, qs, run_probe(names, qs)


def test_model_shape_matches(ref, comparison):
    names, _, out = comparison
    assert out["robot"] == ref.model.name == "hoap3"
    assert sorted(out["joint_names"]) == sorted(ref.joint_names)
    assert ref.model.nq == ref.model.nv == 28
    body_frames = {f.name for f in ref.model.frames if f.type == pin.FrameType.BODY}
    assert set(out["frames"]) == body_frames
    for n in ("l_sole", "r_sole", "l_grasp", "r_grasp", "head_camera", "imu_link", "base_link", "chest_link"):
        assert n in out["frames"]
    assert abs(out["total_mass_kg"] - pin.computeTotalMass(ref.ff_model)) < TOL
    assert abs(out["total_mass_kg"] - 8.804) < 1e-9


def test_limits_match(ref, comparison):
    _, _, out = comparison
    for name, (lower, upper, effort, velocity) in out["limits"].items():
        i = ref.idx_q[name]
        assert lower == pytest.approx(ref.model.lowerPositionLimit[i], abs=1e-12), name
        assert upper == pytest.approx(ref.model.upperPositionLimit[i], abs=1e-12), name
        assert effort == pytest.approx(ref.model.effortLimit[ref.idx_v[name]], abs=1e-12), name
        assert velocity == pytest.approx(ref.model.velocityLimit[ref.idx_v[name]], abs=1e-12), name
        assert lower < 0.0 < upper, f"{name}: q = 0 is not strictly inside the limits"


def assert_equal_to_pinocchio(ref, names, qs, out):
    """Every frame's pose and Jacobian, the CoM and its Jacobian of the probe's output equal Pinocchio's."""
    frames = out["frames"]
    fids = [ref.frame_id(f) for f in frames]
    cols = [ref.idx_v[n] for n in names]
    ff_cols = [ref.ff_idx_v[n] for n in names]
    assert len(out["results"]) == len(qs)
    worst = {"pose": 0.0, "jacobian": 0.0, "com": 0.0, "com_jacobian": 0.0}
    for k, (values, result) in enumerate(zip(qs, out["results"])):
        q = ref.q(names, values)
        pin.forwardKinematics(ref.model, ref.data, q)
        pin.updateFramePlacements(ref.model, ref.data)
        pin.computeJointJacobians(ref.model, ref.data, q)
        poses = np.array(result["poses"])
        jacobians = np.array(result["jacobians"])
        for f, (name, fid) in enumerate(zip(frames, fids)):
            oMf = ref.data.oMf[fid]
            expected = np.concatenate([oMf.translation, oMf.rotation.reshape(-1)])
            err = np.max(np.abs(poses[f] - expected))
            worst["pose"] = max(worst["pose"], err)
            assert err < TOL, f"configuration {k}, frame {name}: pose differs by {err}"
            J = pin.getFrameJacobian(ref.model, ref.data, fid, pin.LOCAL_WORLD_ALIGNED)[:, cols]
            err = np.max(np.abs(jacobians[f].reshape(6, len(names)) - J))
            worst["jacobian"] = max(worst["jacobian"], err)
            assert err < TOL, f"configuration {k}, frame {name}: Jacobian differs by {err}"

        q_ff = np.concatenate([[0, 0, 0, 0, 0, 0, 1], q])
        com = pin.centerOfMass(ref.ff_model, ref.ff_data, q_ff)
        err = np.max(np.abs(np.array(result["com"]) - com))
        worst["com"] = max(worst["com"], err)
        assert err < TOL, f"configuration {k}: CoM differs by {err}"
        Jcom = pin.jacobianCenterOfMass(ref.ff_model, ref.ff_data, q_ff)[:, ff_cols]
        err = np.max(np.abs(np.array(result["com_jacobian"]).reshape(3, len(names)) - Jcom))
        worst["com_jacobian"] = max(worst["com_jacobian"], err)
        assert err < TOL, f"configuration {k}: CoM Jacobian differs by {err}"
    return worst


def test_poses_jacobians_and_com_equal_pinocchio(ref, comparison):
    names, qs, out = comparison
    assert len(qs) >= 1000
    worst = assert_equal_to_pinocchio(ref, names, qs, out)
    print("largest differences from Pinocchio on hoap3.urdf:", worst)


def random_tree_urdf(rng, links=14):
    """A tree with what HOAP-3 lacks: rotated joint origins, unaligned and negative axes, rotated fixed frames."""
    def vec(lo, hi):
        return " ".join(f"{v:.17g}" for v in rng.uniform(lo, hi, 3))

    axes = ["1 0 0", "0 1 0", "0 0 1", "-1 0 0", "0 -1 0", "0 0 -1"]
    parts = ['<?xml version="1.0"?>', '<robot name="random_tree">']
    for i in range(links):
        m = rng.uniform(0.1, 2.0)
        a, b, c = rng.uniform(0.01, 0.2, 3)
        ixx, iyy, izz = m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12
        parts.append(f'<link name="link{i}"><inertial><origin xyz="{vec(-0.1, 0.1)}" rpy="{vec(-1, 1)}"/>'
                     f'<mass value="{m:.17g}"/><inertia ixx="{ixx:.17g}" ixy="0" ixz="0" iyy="{iyy:.17g}" iyz="0" '
                     f'izz="{izz:.17g}"/></inertial></link>')
    for i in range(1, links):
        parent = int(rng.integers(0, i))
        origin = f'<origin xyz="{vec(-0.2, 0.2)}" rpy="{vec(-np.pi, np.pi)}"/>'
        if i % 5 == 0:
            parts.append(f'<joint name="j{i}" type="fixed"><parent link="link{parent}"/><child link="link{i}"/>'
                         f'{origin}</joint>')
            continue
        if i % 3 == 0:
            v = rng.normal(size=3)
            axis = " ".join(f"{x:.17g}" for x in v / np.linalg.norm(v))
        else:
            axis = axes[i % len(axes)]
        lower, upper = -rng.uniform(0.1, 3.0), rng.uniform(0.1, 3.0)
        parts.append(f'<joint name="j{i}" type="revolute"><parent link="link{parent}"/><child link="link{i}"/>'
                     f'{origin}<axis xyz="{axis}"/>'
                     f'<limit lower="{lower:.17g}" upper="{upper:.17g}" effort="1" velocity="1"/></joint>')
    parts.append("</robot>")
    return "\n".join(parts)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_random_trees_equal_pinocchio(tmp_path, seed):
    rng = np.random.default_rng(seed)
    urdf = tmp_path / f"random_tree_{seed}.urdf"
    urdf.write_text(random_tree_urdf(rng))
    ref = Reference(urdf)
    names = ref.joint_names
    qs = random_configurations(ref, names, 200, seed=seed)
    out = run_probe(names, qs, urdf_path=urdf)
    assert abs(out["total_mass_kg"] - pin.computeTotalMass(ref.ff_model)) < TOL
    worst = assert_equal_to_pinocchio(ref, names, qs, out)
    print(f"largest differences from Pinocchio on random tree {seed}:", worst)


def test_sole_frames_sit_where_the_reference_says(ref):
    pin.forwardKinematics(ref.model, ref.data, pin.neutral(ref.model))
    pin.updateFramePlacements(ref.model, ref.data)
    for name, y in (("l_sole", 0.044), ("r_sole", -0.044)):
        t = ref.data.oMf[ref.frame_id(name)].translation
        assert np.allclose(t, [-0.021, y, -0.305], atol=1e-12), (name, t)


def test_probe_rejects_a_bad_urdf_naming_the_file(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text(URDF.read_text().replace('type="revolute"', 'type="continuous"', 1))
    request = {"urdf_path": str(bad), "joint_names": [], "configurations": []}
    done = subprocess.run([str(probe_path())], input=json.dumps(request).encode(), capture_output=True, timeout=60)
    assert done.returncode != 0
    message = done.stderr.decode(errors="replace")
    assert str(bad) in message and "l_hip_yaw" in message and "continuous" in message, message
