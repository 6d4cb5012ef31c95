#!/usr/bin/env bash
# robomach vs Pinocchio 4.1, forward kinematics and Jacobian of the GP225, in one run.
#
#   bash bench/pinocchio/run.sh            # from anywhere; takes about 2 minutes
#
# 1. builds bench/pinocchio/fk_jacobian.cpp twice with g++ -std=c++17 -O3 -DNDEBUG (no -march):
#    - "lib": with PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION, as Pinocchio's CMake target compiles
#      user code: forwardKinematics / computeFrameJacobian run from the prebuilt
#      libpinocchio_default.so of the pip wheel;
#    - "hdr": without it: the same algorithms compiled from the headers in our translation unit;
# 2. runs `cargo bench -p robomach --bench kinematics -- --output-format bencher` (writing the
#    1024 poses with robomach's results to build/robomach_poses.txt);
# 3. runs both Pinocchio binaries (each cross-checks tool0 pose and the TCP Jacobian against
#    robomach to 1e-12 on all 1024 poses, then times) and the Python API for reference;
# 4. prints one table. Not part of the test suite; build products stay in build/ (git-ignored).
#
# Needs: the `pin` wheel (Pinocchio 4.1; `import pinocchio`), Eigen headers (Debian
# libeigen3-dev) and the urdfdom headers the wheel was built against (PyPI
# cmeel-urdfdom-headers 3.0.0, a build-only dependency the wheel does not pull in). Missing
# ones are installed.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
build="$here/build"
urdf="$root/samples/robots/gp225.urdf"
mkdir -p "$build"

py="${PYTHON:-python3}"
prefix="$("$py" -c 'import cmeel, os; print(os.path.join(os.path.dirname(cmeel.__path__[0]), "cmeel.prefix"))' 2>/dev/null || true)"
if [[ -z "$prefix" || ! -d "$prefix/include/pinocchio" ]]; then
  echo "Pinocchio C++ headers not found (pip install pin==4.1.0)" >&2
  exit 1
fi
if [[ ! -f /usr/include/eigen3/Eigen/Core ]]; then
  echo "installing libeigen3-dev" >&2
  apt-get update -qq && apt-get install -y -qq libeigen3-dev >/dev/null
fi
if [[ ! -f "$prefix/include/urdfdom_headers/urdf_model/model.h" ]]; then
  echo "installing cmeel-urdfdom-headers 3.0.0" >&2
  "$py" -m pip install -q cmeel-urdfdom-headers==3.0.0
fi

cxx="${CXX:-g++}"
cxxflags=(-std=c++17 -O3 -DNDEBUG)
defs=(-DPINOCCHIO_WITH_URDFDOM -DPINOCCHIO_URDFDOM_HEADERS_MAJOR_VERSION=3 -DPINOCCHIO_URDFDOM_HEADERS_MINOR_VERSION=0
      -DPINOCCHIO_URDFDOM_HEADERS_PATCH_VERSION=0 -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30
      -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_FUSION_INVOKE_MAX_ARITY=12)
incs=(-I"$prefix/include" -I"$prefix/include/urdfdom_headers" -I/usr/include/eigen3)
libs=(-L"$prefix/lib" -Wl,-rpath,"$prefix/lib" -lpinocchio_parsers -lpinocchio_default)
build_one() { # name extra-flags...
  local out="$build/fk_jacobian_$1"
  shift
  if [[ ! -x "$out" || "$here/fk_jacobian.cpp" -nt "$out" || "$0" -nt "$out" ]]; then
    echo "building $out: $cxx ${cxxflags[*]} $*" >&2
    "$cxx" "${cxxflags[@]}" "$@" "${defs[@]}" "${incs[@]}" "$here/fk_jacobian.cpp" -o "$out" "${libs[@]}"
  fi
}
build_one lib -DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION
build_one hdr

echo "== robomach (criterion, release) ==" >&2
poses="$build/robomach_poses.txt"
(cd "$root" && ROBOMACH_POSES_OUT="$poses" cargo bench -q -p robomach --bench kinematics -- --output-format bencher) \
  | tee "$build/robomach.txt" >&2

echo "== Pinocchio C++, prebuilt library instantiations ==" >&2
"$build/fk_jacobian_lib" "$urdf" "$poses" | tee "$build/pinocchio_lib.txt" >&2
echo "== Pinocchio C++, header-only build ==" >&2
"$build/fk_jacobian_hdr" "$urdf" "$poses" | tee "$build/pinocchio_hdr.txt" >&2
echo "== Pinocchio Python API (includes Python call overhead) ==" >&2
"$py" "$here/fk_jacobian.py" "$urdf" "$poses" | tee "$build/pinocchio_py.txt" >&2

"$py" - "$build" <<'EOF'
import os, re, sys, platform
build = sys.argv[1]
def results(name):
    out = {}
    for line in open(os.path.join(build, name)):
        m = re.match(r"RESULT (\S+) ([0-9.]+)", line)
        if m:
            out[m.group(1)] = float(m.group(2))
    return out
rm = {}
for line in open(os.path.join(build, "robomach.txt")):
    m = re.match(r"test kinematics/(\S+) \.\.\. bench:\s+([0-9,]+) ns/iter", line)
    if m:
        rm[m.group(1)] = float(m.group(2).replace(",", ""))
lib, hdr, py = results("pinocchio_lib.txt"), results("pinocchio_hdr.txt"), results("pinocchio_py.txt")
check = [l.split() for l in open(os.path.join(build, "pinocchio_lib.txt")) if l.startswith("CHECK")]
rows = [
    ("FK: flange/tool0 pose", "fk", "fk", "py_fk", "forwardKinematics + updateFramePlacement"),
    ("FK + Jacobian (0.3 m TCP)", "fk_jacobian", "fk_jacobian", "py_fk_jacobian", "computeFrameJacobian(LWA) (does its own FK)"),
    ("FK + Jacobian (0.3 m TCP)", "fk_jacobian", "joint_jacobians", None, "computeJointJacobians + getFrameJacobian"),
    ("IK, all solutions", "ik_all", None, None, "(no closed-form IK in Pinocchio)"),
    ("IK, nearest on branch", "ik_nearest", None, None, "(no closed-form IK in Pinocchio)"),
]
f = lambda v: f"{v:8.0f}" if v is not None else "       -"
r = lambda a, b: f"{b / a:6.2f}x" if a and b else "      -"
cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "?")
print()
print(f"GP225, 1024 random in-limit poses cycled; per-call median [ns]; {cpu}, {os.cpu_count()} cpus")
print("ratio = Pinocchio ns / robomach ns (> 1: robomach faster); C++ built with g++ -std=c++17 -O3 -DNDEBUG")
print(f"{'operation':28s} {'robomach':>8s} {'pin lib':>8s} {'ratio':>7s} {'pin hdr':>8s} {'ratio':>7s} {'pin py*':>8s}  Pinocchio call")
for label, rk, pk, pyk, what in rows:
    a = rm.get(rk)
    b = lib.get(pk) if pk else None
    c = hdr.get(pk) if pk else None
    d = py.get(pyk) if pyk else None
    print(f"{label:28s} {f(a)} {f(b)} {r(a, b)} {f(c)} {r(a, c)} {f(d)}  {what}")
print(f"* pin py: through the Python API, INCLUDES Python call overhead (bare loop {py.get('py_loop_overhead', float('nan')):.0f} ns/iter)")
if check:
    c = check[0]
    print(f"cross-check (1024 poses): poses identical (max |dq| {c[2]}), tool0 max |dp| {c[4]} m, max |dR| {c[6]}, "
          f"TCP Jacobian max |dJ| {c[8]}: {c[9]} (tolerance 1e-12)")
EOF
