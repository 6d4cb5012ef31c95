#!/usr/bin/env python3
"""2-DOF milling lobe diagram, Rust vs a straightforward NumPy/SciPy implementation of the same
method on the same grid, same run (issue 15 performance).

Method (both sides): first-order full discretization (Ding et al. 2010) of the milling delay
equation with the directional coefficients averaged over each interval (Insperger & Stepan), m = 40
intervals per tooth period, 200 spindle speeds 5-25 krpm, critical depth by a coarse scan in
0.2 mm steps up to 10 mm then bisection to 0.01 mm (the rule of
`native/src/chatter/full_discretization.rs`). Benchmark system of docs/data.md section 3
(922 Hz, zeta 0.011, 1.34e6 N/m in x and y, K_t 600, K_n 200 N/mm2, 2 teeth).

The NumPy side is the textbook form: the full (2n + 2m)-dimensional state (modal states plus the
m delayed tool displacements), one dense step matrix per interval, their product, and
numpy.linalg.eigvals. The Rust side keeps only the history slots the cut reads, steps the
uncoupled modes block by block and collapses free-flight runs (`cargo run --release --example
chatter_lobes_timing`).

Usage: python3 bench/chatter_numpy/compare.py [a_e/D] [up|down]   (default 0.05 down)
Run on one core for the single-core figure:  taskset -c 0 python3 bench/chatter_numpy/compare.py
"""
import json
import os
import subprocess
import sys
import time

import numpy as np
from scipy.linalg import expm

FN, ZETA, K = 922.0, 0.011, 1.34e6
KT, KN, TEETH, D = 6e8, 2e8, 2, 0.01


def window(ae_over_d, mode):
    a = np.arccos(1.0 - 2.0 * ae_over_d)
    return (0.0, a) if mode == "up" else (np.pi - a, np.pi)


def integral(p0, p1):
    """int_{p0}^{p1} B(phi) dphi for the xy rows (closed form, K_a = 0)."""
    kr = KN / KT

    def prim(p):
        s2, c2 = np.sin(2 * p), np.cos(2 * p)
        return np.array([[0.25 * c2 - kr * (0.5 * p - 0.25 * s2), -(0.5 * p + 0.25 * s2) + 0.25 * kr * c2],
                         [(0.5 * p - 0.25 * s2) + 0.25 * kr * c2, -0.25 * c2 - kr * (0.5 * p + 0.25 * s2)]])

    return prim(p1) - prim(p0)


def interval_average(st, ex, t0, t1):
    acc = np.zeros((2, 2))
    for j in range(TEETH):
        a, b = t0 + 2 * np.pi * j / TEETH, t1 + 2 * np.pi * j / TEETH
        for k in range(int(np.floor((a - ex) / (2 * np.pi))), int(np.ceil((b - st) / (2 * np.pi))) + 1):
            off = 2 * np.pi * k
            lo, hi = max(a, st + off), min(b, ex + off)
            if hi > lo:
                acc += integral(lo - off, hi - off)
    return acc / (t1 - t0)


def main():
    ae = float(sys.argv[1]) if len(sys.argv) > 1 else 0.05
    mode = sys.argv[2] if len(sys.argv) > 2 else "down"
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    out = subprocess.check_output(
        ["cargo", "run", "--release", "-q", "-p", "robomach", "--example", "chatter_lobes_timing", "--", str(ae), mode, "5"],
        cwd=root, text=True)
    rust = json.loads(out.strip().splitlines()[-1])

    m, n = 40, 2
    st, ex = window(ae, mode)
    wn = 2 * np.pi * FN
    mass = K / wn ** 2
    shape = 1.0 / np.sqrt(mass)  # mass-normalised, mode 0 along x, mode 1 along y
    S = np.zeros((2, 2 * n))
    S[0, 0] = S[1, 2] = shape
    B = [KT * interval_average(st, ex, i * np.pi / m, (i + 1) * np.pi / m) for i in range(m)]  # 2 teeth: T = pi in angle
    speeds = np.linspace(5000.0, 25000.0, 200)
    dim = 2 * n + 2 * m

    def radius(rpm, depth, steps):
        phi0, psi0, psi1 = steps
        U = np.eye(dim)
        for i in range(m):
            W = depth * (shape * np.vstack([B[i][0], B[i][1]]))  # modal force per unit r_xy: mode 0 = x row, mode 1 = y row
            d0 = (psi0 - psi1) @ W
            d1 = psi1 @ W
            inv = np.linalg.inv(np.eye(2 * n) - d1 @ S)
            P = np.zeros((dim, dim))
            P[:2 * n, :2 * n] = inv @ (phi0 + d0 @ S)
            P[:2 * n, 2 * n + 2 * (m - 1):] = -inv @ d0
            P[:2 * n, 2 * n + 2 * (m - 2):2 * n + 2 * (m - 1)] += -inv @ d1
            P[2 * n:2 * n + 2, :2 * n] = S
            for j in range(2, m + 1):
                P[2 * n + 2 * (j - 1):2 * n + 2 * j, 2 * n + 2 * (j - 2):2 * n + 2 * (j - 1)] = np.eye(2)
            U = P @ U
        return np.max(np.abs(np.linalg.eigvals(U)))

    t0 = time.perf_counter()
    depths = []
    for rpm in speeds:
        dt = 60.0 / (TEETH * rpm) / m
        aug = np.zeros((4, 4))
        aug[0, 1], aug[1, 0], aug[1, 1], aug[1, 2], aug[2, 3] = 1.0, -wn ** 2, -2 * ZETA * wn, 1.0, 1.0 / dt
        e = expm(aug * dt)
        phi0 = np.kron(np.eye(n), e[:2, :2])
        psi0 = np.kron(np.eye(n), e[:2, 2:3])
        psi1 = np.kron(np.eye(n), e[:2, 3:4])
        steps = (phi0, psi0, psi1)
        stable, a = 0.0, 0.2e-3
        crit = None
        while True:
            if radius(rpm, a, steps) >= 1.0:
                break
            stable = a
            if a >= 10e-3:
                crit = float("inf")
                break
            a = min(a + 0.2e-3, 10e-3)
        if crit is None:
            unstable = a
            while unstable - stable > 0.01e-3:
                mid = 0.5 * (stable + unstable)
                if radius(rpm, mid, steps) >= 1.0:
                    unstable = mid
                else:
                    stable = mid
            crit = 0.5 * (stable + unstable)
        depths.append(crit)
    t_np = time.perf_counter() - t0
    r = np.array([np.inf if v is None else v for v in rust["depths"]])
    p = np.array(depths)
    fin = np.isfinite(r) & np.isfinite(p)
    print(f"case: a_e/D = {ae}, {mode} milling, m = {m}, 200 speeds 5-25 krpm, depth to 0.01 mm")
    print(f"Rust (one thread, best of 5): {rust['seconds'] * 1e3:.1f} ms")
    print(f"NumPy {np.__version__} dense        : {t_np:.2f} s")
    print(f"ratio NumPy / Rust           : {t_np / rust['seconds']:.0f}")
    print(f"same finite/unbounded speeds : {bool(np.all(np.isfinite(r) == np.isfinite(p)))}")
    print(f"max |depth difference|       : {np.max(np.abs(r[fin] - p[fin])) * 1e3:.4f} mm (bisection tolerance 0.01 mm)")


if __name__ == "__main__":
    main()
