"""Pinocchio through its Python API, for reference (see run.sh).

Same model, tcp frame and 1024 poses as fk_jacobian.cpp (same LCG). Every figure INCLUDES the
Python call overhead (argument conversion, numpy result allocation for the Jacobian, the loop
itself); the bare loop cost is printed separately. Usage: python3 fk_jacobian.py <gp225.urdf> [robomach_poses.txt] (the file, if given, is used to
check that the poses are bit-identical to robomach's). Output: human-readable lines plus "RESULT <name> <ns>" lines.
"""

import math
import sys
import time

import numpy as np
import pinocchio as pin

N_POSES = 1024
SEED = 12345
MASK64 = (1 << 64) - 1
LIMITS_DEG = [(-180.0, 180.0), (-60.0, 76.0), (-86.0, 90.0), (-360.0, 360.0), (-125.0, 125.0), (-360.0, 360.0)]


def random_poses():
    rad_per_deg = math.pi / 180.0
    seed = SEED
    poses = []
    for _ in range(N_POSES):
        q = np.empty(6)
        for i, (lo_deg, hi_deg) in enumerate(LIMITS_DEG):
            seed = (seed * 6364136223846793005 + 1442695040888963407) & MASK64
            u = float(seed >> 11) / float(1 << 53)
            lo, hi = lo_deg * rad_per_deg, hi_deg * rad_per_deg
            q[i] = lo + (hi - lo) * u
        poses.append(q)
    return poses


def per_call_ns(fn, poses, rounds=7, min_time=0.3):
    """Median over rounds of the per-call time [ns] of fn(q) over the cycled poses."""
    reps = 1
    while True:
        t0 = time.perf_counter()
        for _ in range(reps):
            for q in poses:
                fn(q)
        dt = time.perf_counter() - t0
        if dt > 0.05:
            reps = max(1, int(reps * min_time / dt))
            break
        reps *= 4
    samples = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(reps):
            for q in poses:
                fn(q)
        samples.append((time.perf_counter() - t0) * 1e9 / (reps * len(poses)))
    samples.sort()
    return samples[len(samples) // 2]


def main():
    model = pin.buildModelFromUrdf(sys.argv[1])
    tool0 = model.getFrameId("tool0")
    f0 = model.frames[tool0]
    offset = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.3]))
    tcp = model.addFrame(pin.Frame("tcp", f0.parentJoint, tool0, f0.placement * offset, pin.FrameType.OP_FRAME))
    data = model.createData()
    poses = random_poses()
    if len(sys.argv) > 2:
        ref = np.loadtxt(sys.argv[2])[:, :6]
        dq = float(np.max(np.abs(np.array(poses) - ref)))
        print(f"poses vs robomach: max |dq| {dq:.3g} ({'identical' if dq == 0.0 else 'DIFFERENT'})")
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    fk_, upd, cfj = pin.forwardKinematics, pin.updateFramePlacement, pin.computeFrameJacobian

    def loop_only(q):
        pass

    def fk(q):
        fk_(model, data, q)
        upd(model, data, tool0)

    def fk_jacobian(q):
        # computeFrameJacobian runs the forward pass itself (calling forwardKinematics first
        # would run FK twice).
        cfj(model, data, q, tcp, lwa)

    results = {
        "py_loop_overhead": per_call_ns(loop_only, poses),
        "py_fk": per_call_ns(fk, poses),
        "py_fk_jacobian": per_call_ns(fk_jacobian, poses),
    }
    print(f"pinocchio {pin.__version__} via Python {sys.version.split()[0]} (figures include Python call overhead)")
    for name, ns in results.items():
        print(f"{name:28s} {ns:9.1f} ns")
    for name, ns in results.items():
        print(f"RESULT {name} {ns:.2f}")


if __name__ == "__main__":
    main()
