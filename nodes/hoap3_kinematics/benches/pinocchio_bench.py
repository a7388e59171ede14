"""Times Pinocchio (the `pin` wheel, through its Python bindings) on config/hoap3.urdf for the same operations as
the crate's criterion bench: FK of every frame, FK of one frame, one frame Jacobian (LOCAL_WORLD_ALIGNED), CoM.

Run alone (`.venv/bin/python nodes/hoap3_kinematics/benches/pinocchio_bench.py`) or from `cargo bench -p
hoap3_kinematics`, which prints these figures beside its own. Prints a table on stderr and one JSON object
(nanoseconds per call) on stdout.
"""
import json
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

URDF = Path(__file__).resolve().parents[3] / "config" / "hoap3.urdf"
FRAME = "l_sole"


def per_call_ns(fn, qs, repeats=7, min_time_s=0.2):
    """Best of `repeats` batches of calls cycling through `qs`, in ns per call (best: least disturbed by the OS)."""
    n = len(qs)
    calls = n
    while True:  # grow the batch until it lasts long enough to time
        t0 = time.perf_counter()
        for i in range(calls):
            fn(qs[i % n])
        if time.perf_counter() - t0 > min_time_s / repeats:
            break
        calls *= 2
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for i in range(calls):
            fn(qs[i % n])
        best = min(best, (time.perf_counter() - t0) / calls)
    return best * 1e9


def main():
    model = pin.buildModelFromUrdf(str(URDF))
    data = model.createData()
    ff_model = pin.buildModelFromUrdf(str(URDF), pin.JointModelFreeFlyer())
    ff_data = ff_model.createData()
    fid = model.getFrameId(FRAME, pin.BODY)
    rng = np.random.default_rng(1)
    qs = [rng.uniform(model.lowerPositionLimit, model.upperPositionLimit) for _ in range(256)]
    ff_qs = [np.concatenate([[0, 0, 0, 0, 0, 0, 1], q]) for q in qs]

    def fk_all(q):
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)

    def fk_one(q):
        # Pinocchio has no single-chain FK: its cheapest path to one frame is all joints, then that frame.
        pin.forwardKinematics(model, data, q)
        return pin.updateFramePlacement(model, data, fid)

    def jacobian(q):
        return pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)

    def com(q):
        return pin.centerOfMass(ff_model, ff_data, q)

    def python_call(q):
        return q

    figures = {
        "pinocchio_version": pin.__version__,
        "fk_all_frames_ns": per_call_ns(fk_all, qs),
        "fk_one_frame_ns": per_call_ns(fk_one, qs),
        "frame_jacobian_ns": per_call_ns(jacobian, qs),
        "center_of_mass_ns": per_call_ns(com, ff_qs),
        "python_call_overhead_ns": per_call_ns(python_call, qs),
        "frames": model.nframes,
        "joints": model.njoints - 1,
    }
    for key, value in figures.items():
        if key.endswith("_ns"):
            print(f"pinocchio {figures['pinocchio_version']} (Python) {key[:-3]:<24} {value:8.0f} ns", file=sys.stderr)
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
