#!/usr/bin/env python3
"""Case 2, 60 s, rigid-link spring-joint GP225: robomach's time integration vs MuJoCo, same run.

1. Runs the Rust example `dynamics_case2` (release). It times robomach on the 60 s process at a
   fixed pose (published case 2 force history, 40 step averages per tooth period, exact
   state transition and Newmark) and writes the model numbers (bodies in the robot base at the
   pose, joint axes, springs, dampers, tool tip, step, forces) and its tool deviation at every step.
2. Builds the equivalent MJCF from those numbers (`mjcf()` below): a serial chain of bodies with
   world-aligned frames at the joint points, the same masses, centres of mass and full inertia
   tensors (so MuJoCo's M(q) is ours), hinge joints on the same axes with the joint stiffness
   (spring reference = the pose) and damping of docs/data.md, no gravity, no contacts, and three
   site actuators applying the force at the tool tip along base x, y, z.
3. Runs MuJoCo natively (`mujoco.rollout`, no Python per step) for the same number of steps at the
   same step with the same piecewise-constant force, in chunks, and times it.
4. Prints both times, the ratio and the difference in tool deviation (max over all steps of
   |d_robomach - d_mujoco| relative to max |d|, and of the last-second means).

Usage: python3 bench/mujoco/compare.py [--integrator implicitfast|Euler|RK4]   (pip install mujoco)
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

try:
    import mujoco
    from mujoco import rollout
except ImportError:
    subprocess.check_call([sys.executable, "-m", "pip", "install", "-q", "mujoco"])
    import mujoco
    from mujoco import rollout


def g(x):
    """A float as MJCF text, full precision."""
    return repr(float(x))


def mjcf(d, integrator):
    """The equivalent MJCF of the fixed-pose rigid-link spring-joint model."""
    pts = [np.array(p) for p in d["joint_points"]]
    xml = [
        '<mujoco model="gp225 case 2">',
        f'  <option timestep="{g(d["step"])}" gravity="0 0 0" integrator="{integrator}"><flag contact="disable"/></option>',
        "  <worldbody>",
    ]
    parent = np.zeros(3)
    for i in range(6):
        b = d["bodies"][i]
        pos = pts[i] - parent
        com = np.array(b["com"]) - pts[i]
        ixx, iyy, izz, ixy, ixz, iyz = b["inertia"]
        ax = d["joint_axes"][i]
        xml += [
            "  " * (i + 2) + f'<body name="link{i + 1}" pos="{g(pos[0])} {g(pos[1])} {g(pos[2])}">',
            "  " * (i + 3)
            + f'<joint name="j{i + 1}" type="hinge" pos="0 0 0" axis="{g(ax[0])} {g(ax[1])} {g(ax[2])}" '
            + f'stiffness="{g(d["stiffness"][i])}" damping="{g(d["damping"][i])}" springref="0"/>',
            "  " * (i + 3)
            + f'<inertial pos="{g(com[0])} {g(com[1])} {g(com[2])}" mass="{g(b["mass"])}" '
            + f'fullinertia="{g(ixx)} {g(iyy)} {g(izz)} {g(ixy)} {g(ixz)} {g(iyz)}"/>',
        ]
        parent = pts[i]
    tip = np.array(d["tool_tip"]) - pts[5]
    xml.append("  " * 8 + f'<site name="tool" pos="{g(tip[0])} {g(tip[1])} {g(tip[2])}"/>')
    for i in reversed(range(6)):
        xml.append("  " * (i + 2) + "</body>")
    xml += [
        "  </worldbody>",
        "  <actuator>",
        '    <motor name="fx" site="tool" gear="1 0 0 0 0 0" ctrllimited="false"/>',
        '    <motor name="fy" site="tool" gear="0 1 0 0 0 0" ctrllimited="false"/>',
        '    <motor name="fz" site="tool" gear="0 0 1 0 0 0" ctrllimited="false"/>',
        "  </actuator>",
        '  <sensor><framepos objtype="site" objname="tool"/></sensor>',
        "</mujoco>",
    ]
    return "\n".join(xml)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--integrator", default="implicitfast")
    ap.add_argument("--chunk", type=int, default=100_000, help="steps per native rollout call")
    args = ap.parse_args()
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.check_call(
            ["cargo", "run", "--release", "-q", "-p", "robomach", "--example", "dynamics_case2", "--", tmp, "--no-flexible"],
            cwd=root,
            stdout=sys.stderr,
        )
        d = json.load(open(os.path.join(tmp, "case2.json")))
        ours = np.fromfile(os.path.join(tmp, "rust_deviation.f64"), dtype="<f8").reshape(-1, 3)
    steps, h = d["steps"], d["step"]
    forces = np.array(d["forces"])
    model = mujoco.MjModel.from_xml_string(mjcf(d, args.integrator))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    tip0 = data.site("tool").xpos.copy()
    assert np.allclose(tip0, d["tool_tip"], atol=1e-12), (tip0, d["tool_tip"])
    # The same M(q): MuJoCo's joint-space inertia at the pose vs the Rust CRBA is implicit in the
    # bodies; report MuJoCo's for the record.
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    nstate = mujoco.mj_stateSize(model, spec)
    state = np.zeros(nstate)
    mujoco.mj_getState(model, data, state, spec)
    control = np.tile(forces, (-(-steps // len(forces)), 1))[:steps]
    theirs = np.empty((steps, 3))
    t0, c0 = time.perf_counter(), time.process_time()
    k = 0
    while k < steps:
        n = min(args.chunk, steps - k)
        st, sens = rollout.rollout(model, data, state[None, :], control[None, k : k + n, :])
        theirs[k : k + n] = sens[0, :, 0:3] - tip0
        state = st[0, -1, :]
        k += n
    t_mj, c_mj = time.perf_counter() - t0, time.process_time() - c0
    dmax = np.abs(ours).max()
    diff = np.abs(ours - theirs).max() / dmax
    last = int(round(1.0 / h))
    m_ours, m_theirs = ours[-last:].mean(axis=0), theirs[-last:].mean(axis=0)
    mean_diff = np.abs(m_ours - m_theirs).max() / np.abs(m_ours).max()
    r_wall, r_cpu = d["rust_exact_wall_s"], d["rust_exact_cpu_s"]
    print(f"case 2, 60 s of process, {steps} steps of {h:.4e} s, rigid-link spring-joint GP225 at a fixed pose")
    print(f"robomach exact transition : {r_wall:.3f} s wall, {r_cpu:.2f} s CPU")
    print(f"robomach Newmark          : {d['rust_newmark_wall_s']:.3f} s wall, {d['rust_newmark_cpu_s']:.2f} s CPU")
    print(f"MuJoCo {mujoco.__version__} ({args.integrator}, native rollout): {t_mj:.3f} s wall, {c_mj:.2f} s CPU")
    print(f"ratio MuJoCo / robomach   : {t_mj / r_wall:.1f}x wall" + (f", {c_mj / r_cpu:.1f}x CPU" if r_cpu > 0 else ""))
    print(f"tool deviation difference : max over all steps {diff * 100:.3f} % of max |d| ({dmax * 1e6:.1f} um); last-second means {mean_diff * 100:.4f} %")
    print(f"last-second mean deviation [um]: robomach {np.round(m_ours * 1e6, 3)}, MuJoCo {np.round(m_theirs * 1e6, 3)}")
    print("(the machine may be shared: CPU times are the fairer figure)")
    return 0 if diff < 0.005 else 1


if __name__ == "__main__":
    sys.exit(main())
