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
3. Runs MuJoCo for the same number of steps at the same step with the same piecewise-constant
   force in its fastest fair form: `step_loop.c` beside this script, built here with the C
   compiler against the headers and libmujoco of the wheel, calls mj_step in a plain C loop
   (no Python per step, nothing recorded but the tool position). For reference it also times
   the Python package's native `mujoco.rollout` (chunks; records the whole state every step).
4. Prints the times, the ratios (against the C loop: the fair figure) and the difference in
   tool deviation (max over all steps of |d_robomach - d_mujoco| relative to max |d|, and of
   the last-second means) for both MuJoCo runs.

Usage: python3 bench/mujoco/compare.py [--integrator implicitfast|Euler|RK4]   (pip install mujoco; cc)
"""
import argparse
import glob
import json
import os
import shutil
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


def build_step_loop(tmp):
    """Compile step_loop.c against the wheel's C headers and shared library."""
    pkg = os.path.dirname(mujoco.__file__)
    lib = sorted(glob.glob(os.path.join(pkg, "libmujoco.so*")))
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not lib or not cc:
        raise SystemExit("need the mujoco wheel's libmujoco.so and a C compiler (cc/gcc)")
    exe = os.path.join(tmp, "step_loop")
    src = os.path.join(os.path.dirname(os.path.abspath(__file__)), "step_loop.c")
    subprocess.check_call(
        [cc, "-O2", "-o", exe, src, "-I", os.path.join(pkg, "include"), lib[0], f"-Wl,-rpath,{pkg}"],
        stdout=sys.stderr,
    )
    return exe


def run_step_loop(exe, tmp, xml, forces, steps):
    """MuJoCo's C API in a C loop: (wall s, CPU s, tool positions per step)."""
    model_path, force_path, out_path = (os.path.join(tmp, n) for n in ("model.xml", "forces.f64", "tool.f64"))
    open(model_path, "w").write(xml)
    np.ascontiguousarray(forces, dtype="<f8").tofile(force_path)
    out = subprocess.check_output([exe, model_path, force_path, str(steps), out_path], text=True)
    fields = next(line.split() for line in out.splitlines() if line.startswith("RESULT"))
    return float(fields[2]), float(fields[4]), np.fromfile(out_path, dtype="<f8").reshape(-1, 3)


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
        xml = mjcf(d, args.integrator)
        exe = build_step_loop(tmp)
        t_c, c_c, tool_c = run_step_loop(exe, tmp, xml, forces, steps)
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    tip0 = data.site("tool").xpos.copy()
    assert np.allclose(tip0, d["tool_tip"], atol=1e-12), (tip0, d["tool_tip"])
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
    theirs_c = tool_c - tip0
    dmax = np.abs(ours).max()
    last = int(round(1.0 / h))
    m_ours = ours[-last:].mean(axis=0)

    def agreement(other):
        diff = np.abs(ours - other).max() / dmax
        m_other = other[-last:].mean(axis=0)
        return diff, np.abs(m_ours - m_other).max() / np.abs(m_ours).max(), m_other

    diff_c, mean_c, m_c = agreement(theirs_c)
    diff_r, mean_r, m_r = agreement(theirs)
    r_wall, r_cpu = d["rust_exact_wall_s"], d["rust_exact_cpu_s"]
    ratio = lambda t, c: f"{t / r_wall:.1f}x wall" + (f", {c / r_cpu:.1f}x CPU" if r_cpu > 0 else "")
    print(f"case 2, 60 s of process, {steps} steps of {h:.4e} s, rigid-link spring-joint GP225 at a fixed pose")
    print(f"robomach exact transition          : {r_wall:.3f} s wall, {r_cpu:.2f} s CPU")
    print(f"robomach Newmark                   : {d['rust_newmark_wall_s']:.3f} s wall, {d['rust_newmark_cpu_s']:.2f} s CPU")
    print(f"MuJoCo {mujoco.__version__} C API, mj_step loop   : {t_c:.3f} s wall, {c_c:.2f} s CPU   ({args.integrator})")
    print(f"MuJoCo {mujoco.__version__} Python rollout        : {t_mj:.3f} s wall, {c_mj:.2f} s CPU   (records the full state per step)")
    print(f"ratio MuJoCo C loop / robomach     : {ratio(t_c, c_c)}   <- the fair figure")
    print(f"ratio MuJoCo rollout / robomach    : {ratio(t_mj, c_mj)}")
    print(f"tool deviation difference, C loop  : max over all steps {diff_c * 100:.3f} % of max |d| ({dmax * 1e6:.1f} um); last-second means {mean_c * 100:.4f} %")
    print(f"tool deviation difference, rollout : max over all steps {diff_r * 100:.3f} % of max |d|; last-second means {mean_r * 100:.4f} %")
    print(f"last-second mean deviation [um]: robomach {np.round(m_ours * 1e6, 3)}, MuJoCo {np.round(m_c * 1e6, 3)}")
    print("(the machine may be shared: CPU times are the fairer figure)")
    return 0 if max(diff_c, diff_r) < 0.005 else 1


if __name__ == "__main__":
    sys.exit(main())
