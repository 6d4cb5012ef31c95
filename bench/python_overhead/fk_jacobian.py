"""Python overhead of robomach's vectorized kinematics (a benchmark, not a test).

Times ``Robot.fk`` and ``Robot.fk_jacobian`` of the installed robomach wheel (build it with
``--release``: ``make bench-python`` does) on 1,000,000 random in-limit GP225 poses, and the Rust
per-pose cost on the same poses (``plugin/examples/fk_jacobian_rust.rs``, run here with
``cargo run --release``): the plain core loop and the binding's own batch kernels. Both single
threaded (``RAYON_NUM_THREADS=1``) and with rayon's default threads. Prints ns/pose and the ratio
Python / Rust kernel (goal: <= 1.5). Python is timed as called (a new output array per call, whose
pages the kernel then faults in) and with ``out=`` (the arrays reused, as the Rust side reuses its
buffers).

    python bench/python_overhead/fk_jacobian.py [--n 1000000] [--repeats 5]
"""

import argparse
import json
import os
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def python_timings(n, repeats, poses_file):
    import numpy as np

    import robomach

    q = np.fromfile(poses_file, dtype="<f8").reshape(-1, 6)
    robot = robomach.Robot.preset("gp225")
    tool = np.eye(4)
    tool[2, 3] = 0.3
    out = {}
    p, j = np.empty((len(q), 4, 4)), np.empty((len(q), 6, 6))
    cases = (
        ("fk", lambda: robot.fk(q, tool)),
        ("fk_jacobian", lambda: robot.fk_jacobian(q, tool)),
        ("fk_out", lambda: robot.fk(q, tool, out=p)),
        ("fk_jacobian_out", lambda: robot.fk_jacobian(q, tool, out=(p, j))),
    )
    for case, f in cases:
        f()  # warm-up (page faults of the first output allocation)
        best = min(_time(f) for _ in range(repeats))
        out[case] = best * 1e9 / len(q)
    return out


def _time(f):
    t = time.perf_counter()
    f()
    return time.perf_counter() - t


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--python-only", metavar="POSES", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.python_only:
        print(json.dumps(python_timings(args.n, args.repeats, args.python_only)))
        return

    import numpy as np

    import robomach

    robot = robomach.Robot.preset("gp225")
    lim = robot.limits
    rng = np.random.default_rng(12345)
    q = lim[:, 0] + (lim[:, 1] - lim[:, 0]) * rng.random((args.n, 6))
    env_base = dict(os.environ)
    # the example links libpython (pyo3); let it find this interpreter's
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    env_base["LD_LIBRARY_PATH"] = os.pathsep.join(p for p in (libdir, env_base.get("LD_LIBRARY_PATH", "")) if p)
    with tempfile.TemporaryDirectory() as tmp:
        poses = Path(tmp) / "poses.f64"
        q.astype("<f8").tofile(poses)
        subprocess.run(
            ["cargo", "build", "--quiet", "--release", "-p", "robomach-python", "--example", "fk_jacobian_rust"],
            cwd=REPO,
            check=True,
            env=env_base,
        )
        target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
        exe = target / "release" / "examples" / "fk_jacobian_rust"
        rows = []
        for threads in ("1", None):
            env = dict(env_base)
            if threads:
                env["RAYON_NUM_THREADS"] = threads
            else:
                env.pop("RAYON_NUM_THREADS", None)
            rust = {}
            text = subprocess.run([str(exe), str(poses), str(args.repeats)], env=env, check=True, capture_output=True, text=True).stdout
            for line in text.splitlines():
                r = json.loads(line)
                rust[r["case"]] = r["ns_per_pose"]
                nthreads = r["threads"]
            py = json.loads(
                subprocess.run(
                    [sys.executable, __file__, "--n", str(args.n), "--repeats", str(args.repeats), "--python-only", str(poses)],
                    env=env,
                    check=True,
                    capture_output=True,
                    text=True,
                ).stdout
            )
            for case in ("fk", "fk_jacobian"):
                rows.append((case, nthreads, py[case], rust[f"kernel_{case}"], rust[f"core_loop_{case}"]))
                rows.append((case + " out=", nthreads, py[case + "_out"], rust[f"kernel_{case}"], rust[f"core_loop_{case}"]))
    print(f"robomach {robomach.__version__}, {args.n} poses, best of {args.repeats}, ns/pose")
    print(f"{'case':<16} {'threads':>7} {'Python':>9} {'Rust kernel':>12} {'Rust loop':>10} {'Py/kernel':>10} {'Py/loop':>8}")
    for case, threads, p, k, loop in rows:
        print(f"{case:<16} {threads:>7} {p:>9.1f} {k:>12.1f} {loop:>10.1f} {p / k:>10.2f} {p / loop:>8.2f}")
    print("goal: Python <= 1.5 x Rust per pose")


if __name__ == "__main__":
    main()
