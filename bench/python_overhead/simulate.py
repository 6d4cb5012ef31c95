"""Python overhead of ``robomach.simulate`` (a benchmark, not a test).

Times ``robomach.simulate(job)`` of the installed robomach wheel (build it with ``--release``:
``make wheel``) on ``samples/jobs/bracket.toml``, the job loaded before (best of N), against the
same ``pipeline::simulate`` called in-process from Rust (``plugin/examples/simulate_rust.rs``,
built here with ``cargo build --release`` or ``--profile dev``), and prints the CLI's "model
time" of the same job (``robomach simulate``; the release or debug binary of the target dir).
Goal: Python within 5 % of the Rust in-process time.

    python bench/python_overhead/simulate.py [--repeats 5] [--profile release|dev] [--job JOB]
"""

import argparse
import json
import os
import re
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def python_best(job_path, repeats):
    import robomach

    job = robomach.Job.from_toml(job_path)
    robomach.simulate(job)  # warm-up
    best, model = float("inf"), float("nan")
    for _ in range(repeats):
        t = time.perf_counter()
        sim = robomach.simulate(job)
        s = time.perf_counter() - t
        if s < best:
            best, model = s, sim.model_seconds
    return best, model


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--profile", choices=("release", "dev"), default="release")
    ap.add_argument("--job", default=str(REPO / "samples" / "jobs" / "bracket.toml"))
    ap.add_argument("--no-build", action="store_true", help="use the example binary already built")
    args = ap.parse_args()
    import robomach

    env = dict(os.environ)
    libdir = sysconfig.get_config_var("LIBDIR") or ""  # the example links libpython (pyo3)
    env["LD_LIBRARY_PATH"] = os.pathsep.join(p for p in (libdir, env.get("LD_LIBRARY_PATH", "")) if p)
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    sub = "release" if args.profile == "release" else "debug"
    if not args.no_build:
        subprocess.run(
            ["cargo", "build", "--quiet", "--profile", args.profile, "-p", "robomach-python", "--example", "simulate_rust"],
            cwd=REPO,
            check=True,
            env=env,
        )
    exe = target / sub / "examples" / "simulate_rust"
    rust = json.loads(
        subprocess.run([str(exe), args.job, str(args.repeats + 1)], env=env, check=True, capture_output=True, text=True).stdout
    )
    py, py_model = python_best(args.job, args.repeats)
    cli = target / sub / "robomach"
    cli_model = None
    if cli.exists():
        with tempfile.TemporaryDirectory() as out:
            text = subprocess.run([str(cli), "--quiet", "simulate", args.job, "--out", out], check=True, capture_output=True, text=True).stdout
        m = re.search(r"model time ([0-9.]+) s", text)
        cli_model = float(m.group(1)) if m else None
    print(f"robomach {robomach.__version__} ({args.profile} profile), {Path(args.job).name}, best of {args.repeats}")
    print(f"{'':<34} {'seconds':>10}")
    print(f"{'Python simulate(job)':<34} {py:>10.4f}   (model_seconds {py_model:.4f})")
    print(f"{'Rust pipeline::simulate':<34} {rust['simulate_seconds']:>10.4f}   (model_seconds {rust['model_seconds']:.4f})")
    if cli_model is not None:
        print(f"{'CLI model time (one run)':<34} {cli_model:>10.4f}")
    ratio = py / rust["simulate_seconds"]
    print(f"Python / Rust = {ratio:.3f} (goal <= 1.05)")


if __name__ == "__main__":
    sys.exit(main())
