#!/usr/bin/env python3
"""CLIK solve time and success rate: the Rust arm planner beside a Pinocchio-based CLIK in Python, on the same
random reachable targets in the same run.

Runs target/release/examples/clik_bench (build it first: `cargo build --release -p arm_planner --examples`),
which solves N targets (forward kinematics of random in-limit arm postures) and writes them to a file; then
solves the same targets here with Pinocchio (`pin`) doing the kinematics and numpy the same algorithm: task
position + approach axis (tool x) or full pose, quaternion/axis error, DLS damped below the same singular-value
threshold, the same gains, tolerances, step cap, limit-keeping projected step and restart postures.

Usage: .venv/bin/python nodes/arm_planner/benches/clik_pinocchio.py [--n 10000] [--bin-dir target/release]
"""
import argparse
import json
import os

# A 5x5 SVD handed to a BLAS thread pool costs far more in wake-ups than it saves; one thread, like the Rust side.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

REPO = Path(__file__).resolve().parents[3]
ARM = ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist")


def reduced_arm(side):
    full = pin.buildModelFromUrdf(str(REPO / "config" / "hoap3.urdf"))
    prefix = side[0]
    keep = {f"{prefix}_{j}" for j in ARM}
    lock = [full.getJointId(n) for n in list(full.names)[1:] if n not in keep]
    model = pin.buildReducedModel(full, lock, pin.neutral(full))
    order = [model.joints[model.getJointId(f"{prefix}_{j}")].idx_q for j in ARM]
    fid = model.getFrameId(f"{prefix}_grasp", pin.BODY)
    return model, model.createData(), fid, np.array(order)


def perpendicular_pair(a):
    helper = np.eye(3)[int(np.argmin(np.abs(a)))]
    u = np.cross(a, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(a, u)


def quat_error(rd, re):
    """Vector part of Q_d Q_e^-1 with the sign flip (short way round)."""
    qd = pin.Quaternion(rd)
    qe = pin.Quaternion(re)
    if qd.coeffs() @ qe.coeffs() < 0:
        qd = pin.Quaternion(-qd.coeffs())
    ed, ee = qd.vec(), qe.vec()
    return qe.w * ed - qd.w * ee - np.cross(ed, ee)


def axis_error(ae, ad):
    c = np.cross(ae, ad)
    s = np.linalg.norm(c)
    cos = float(np.clip(ae @ ad, -1.0, 1.0))
    if s < 1e-12:
        return np.zeros(3) if cos > 0 else perpendicular_pair(ae)[0]
    theta = np.arctan2(s, cos)
    return np.sin(theta / 2) * c / s


def damping(sigma, cfg):
    eps = cfg["singular_value_threshold"]
    return 0.0 if sigma >= eps else cfg["max_damping"] * np.sqrt(1 - (sigma / eps) ** 2)


def dls(j, e, cfg):
    u, s, vt = np.linalg.svd(j, full_matrices=False)
    rank = min(j.shape)
    lam = damping(s[rank - 1] if rank else 0.0, cfg)
    coeff = np.where(s[:rank] ** 2 + lam ** 2 > 1e-300, s[:rank] / (s[:rank] ** 2 + lam ** 2), 0.0)
    return vt[:rank].T @ (coeff * (u[:, :rank].T @ e))


class Solver:
    def __init__(self, side, cfg, task):
        self.model, self.data, self.fid, self.order = reduced_arm(side)
        self.lo = self.model.lowerPositionLimit[self.order]
        self.hi = self.model.upperPositionLimit[self.order]
        self.cfg, self.task = cfg, task

    def fk_jac(self, q):
        qp = np.zeros(self.model.nq)
        qp[self.order] = q
        j = pin.computeFrameJacobian(self.model, self.data, qp, self.fid, pin.LOCAL_WORLD_ALIGNED)[:, self.order]
        pin.updateFramePlacement(self.model, self.data, self.fid)
        m = self.data.oMf[self.fid]
        return m.translation.copy(), m.rotation.copy(), j

    def rows(self, p, r, j, tp, tr):
        ep = tp - p
        if self.task == "pose":
            eo = quat_error(tr, r)
            return np.vstack([j[:3], j[3:]]), np.concatenate([ep, eo]), np.linalg.norm(ep), \
                np.linalg.norm(pin.log3(tr @ r.T))
        ad, ae = tr[:, 0], r[:, 0]
        u, v = perpendicular_pair(ad)
        eo = axis_error(ae, ad)
        jt = np.vstack([j[:3], u @ j[3:], v @ j[3:]])
        ang = float(np.arccos(np.clip(ae @ ad, -1, 1)))
        return jt, np.concatenate([ep, [u @ eo, v @ eo]]), np.linalg.norm(ep), ang

    def step(self, q, tp, tr):
        cfg = self.cfg
        p, r, j = self.fk_jac(q)
        jt, e, ep, eo = self.rows(p, r, j, tp, tr)
        gains = np.array([cfg["position_gain_dt"]] * 3 + [cfg["orientation_gain_dt"]] * (len(e) - 3))
        e = e * gains
        lo, hi = self.lo + cfg["limit_margin_rad"], self.hi - cfg["limit_margin_rad"]
        locked = np.zeros(5, bool)
        dq_locked = np.zeros(5)
        for _ in range(6):
            jf = jt.copy()
            jf[:, locked] = 0.0
            dq = dls(jf, e - jt @ dq_locked, cfg)
            big = np.max(np.abs(dq))
            if big > cfg["max_step_rad"]:
                dq *= cfg["max_step_rad"] / big
            dq[locked] = dq_locked[locked]
            nxt = q + dq
            over = (~locked) & ((nxt > hi) | (nxt < lo))
            if not over.any():
                break
            locked |= over
            dq_locked[over] = np.where(nxt[over] > hi[over], hi[over], lo[over]) - q[over]
            dq = dq_locked.copy()
        return dq, ep, eo

    def attempt(self, seed, tp, tr):
        cfg = self.cfg
        q = seed.copy()
        best, since = np.inf, 0
        for _ in range(cfg["max_iterations"]):
            dq, ep, eo = self.step(q, tp, tr)
            if ep < cfg["position_tolerance_m"] and eo < cfg["orientation_tolerance_rad"]:
                return True
            score = ep + 0.1 * eo
            if score < 0.99 * best:
                best, since = score, 0
            else:
                since += 1
                if since >= 8:
                    return False
            q = q + dq
        return False

    def halton(self, k):
        out = np.zeros(5)
        for i, base in enumerate((2, 3, 5, 7, 11)):
            f, r, n = 1.0, 0.0, k + 1
            while n > 0:
                f /= base
                r += f * (n % base)
                n //= base
            out[i] = r
        m = self.cfg["limit_margin_rad"]
        return (self.lo + m) + (self.hi - self.lo - 2 * m) * out

    def solve(self, tp, tr):
        m = self.cfg["limit_margin_rad"]
        seeds = [np.clip(np.zeros(5), self.lo + m, self.hi - m)]
        for k in range(self.cfg["restarts"] + 1):
            seed = seeds[0] if k == 0 else self.halton(k - 1)
            if self.attempt(seed, tp, tr):
                return True
        return False


def stats(times, ok):
    t = np.sort(np.asarray(times))
    pick = lambda p: float(t[int(round((len(t) - 1) * p))])
    return {"n": len(t), "success": int(ok), "median_us": pick(0.5), "p99_us": pick(0.99), "mean_us": float(t.mean())}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=10000)
    ap.add_argument("--bin-dir", default=os.environ.get("RCP_BIN_DIR", str(REPO / "target" / "release")))
    args = ap.parse_args()
    exe = Path(args.bin_dir) / "examples" / "clik_bench"
    with tempfile.TemporaryDirectory() as tmp:
        tfile = Path(tmp) / "targets.json"
        out = subprocess.run([str(exe), "--n", str(args.n), "--targets", str(tfile)], check=True,
                             capture_output=True, text=True)
        rust = json.loads(out.stdout)
        targets = json.loads(tfile.read_text())
    cfg = rust["config"]
    print(f"{args.n} random reachable targets (FK of random in-limit postures, both arms), start posture q = 0")
    print(f"{'task':<16}{'solver':<22}{'success %':>10}{'median us':>12}{'p99 us':>12}{'mean us':>12}")
    for task in ("position_axis", "pose"):
        solvers = {s: Solver(s, cfg, task) for s in ("left", "right")}
        times, ok = [], 0
        for t in targets:
            x, y, z, w = t["quaternion_xyzw"]
            tr = pin.Quaternion(w, x, y, z).toRotationMatrix()
            tp = np.asarray(t["position"])
            s = solvers[t["side"]]
            t0 = time.perf_counter()
            ok += s.solve(tp, tr)
            times.append((time.perf_counter() - t0) * 1e6)
        py = stats(times, ok)
        rs = rust[task]
        for name, r in (("rust arm_planner", rs), ("python + pinocchio", py)):
            print(f"{task:<16}{name:<22}{100 * r['success'] / r['n']:>10.2f}{r['median_us']:>12.1f}"
                  f"{r['p99_us']:>12.1f}{r['mean_us']:>12.1f}")


if __name__ == "__main__":
    main()
