#!/usr/bin/env python3
"""Craig-Bampton eigenproblem, Rust vs SciPy, same matrices, same run (issue 6 performance).

1. Runs the Rust example `export_link_matrices` (release): it reduces the ~100,000-DOF benchmark
   box tube (20 modes), times the full Craig-Bampton and the eigen-solution alone, and writes the
   fixed-interface K_ii, M_ii to a temporary directory in Matrix Market format.
2. Times SciPy's shift-invert Lanczos on those matrices in its fastest fair forms: `eigsh(K, k=20,
   M=M, sigma=0, which='LM', OPinv=...)` with the shift-invert operator a SuperLU factor of K
   (`splu`) under each fill-reducing column ordering SciPy offers (MMD_AT_PLUS_A, COLAMD,
   MMD_ATA), and for reference its default (`sigma=0` without OPinv: splu with its default
   ordering inside eigsh). The factorization is inside the timing, as it is in Rust's.
3. Prints every time beside Rust's, the ratios (against SciPy's best ordering: the fair figure)
   and the largest relative frequency difference of each.

Usage: python3 bench/scipy_eigsh/compare.py   (installs scipy with pip if missing)
"""
import json
import os
import subprocess
import sys
import tempfile
import time

try:
    import numpy as np
    import scipy
    import scipy.io
    import scipy.sparse.linalg
except ImportError:
    subprocess.check_call([sys.executable, "-m", "pip", "install", "-q", "scipy"])
    import numpy as np
    import scipy
    import scipy.io
    import scipy.sparse.linalg

root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
with tempfile.TemporaryDirectory() as d:
    out = subprocess.check_output(
        ["cargo", "run", "--release", "-q", "-p", "robomach", "--example", "export_link_matrices", "--", d], cwd=root, text=True
    )
    rust = json.loads(out.strip().splitlines()[-1])
    k = scipy.io.mmread(os.path.join(d, "K.mtx")).tocsc()
    m = scipy.io.mmread(os.path.join(d, "M.mtx")).tocsc()
    runs = {}

    def timed(name, solve):
        t0, c0 = time.perf_counter(), time.process_time()
        vals = solve()
        runs[name] = (time.perf_counter() - t0, time.process_time() - c0, np.sort(np.sqrt(np.abs(vals))) / (2 * np.pi))

    def shift_invert(ordering):
        def solve():
            lu = scipy.sparse.linalg.splu(k, permc_spec=ordering)
            op = scipy.sparse.linalg.LinearOperator(k.shape, matvec=lu.solve, dtype=k.dtype)
            return scipy.sparse.linalg.eigsh(k, k=20, M=m, sigma=0, which="LM", OPinv=op)[0]

        return solve

    for ordering in ("MMD_AT_PLUS_A", "COLAMD", "MMD_ATA"):
        timed(f"splu {ordering}", shift_invert(ordering))
    timed("default (sigma=0)", lambda: scipy.sparse.linalg.eigsh(k, k=20, M=m, sigma=0, which="LM")[0])
f_rs = np.array(rust["freqs_hz"])
best = min((v[0], name) for name, v in runs.items() if name.startswith("splu"))[1]
print(f"interior DOF             : {rust['interior_dof']} (full {rust['full_dof']})")
print(f"Rust Craig-Bampton (all) : {rust['rust_craig_bampton_s']:.3f} s wall, {rust['rust_craig_bampton_cpu_s']:.3f} s CPU")
print(f"Rust eigen (factor+Lanczos, 20 modes): {rust['rust_eigen_s']:.3f} s wall, {rust['rust_eigen_cpu_s']:.3f} s CPU")
for name, (t_sp, c_sp, f_sp) in runs.items():
    mark = "   <- SciPy's best: the fair figure" if name == best else ""
    print(f"SciPy {scipy.__version__} eigsh, {name:18s}: {t_sp:8.3f} s wall, {c_sp:8.3f} s CPU; "
          f"/ Rust eigen {t_sp / rust['rust_eigen_s']:6.2f}x wall, {c_sp / rust['rust_eigen_cpu_s']:6.2f}x CPU; "
          f"/ Rust full CB {t_sp / rust['rust_craig_bampton_s']:6.2f}x wall; "
          f"max rel. frequency difference {np.max(np.abs(f_sp - f_rs) / f_sp):.2e}{mark}")
print("(CPU times: the machine may be shared; wall times then mean little)")
print(f"first frequencies [Hz]: {', '.join(f'{v:.2f}' for v in f_rs[:5])}")
