//! Peer check (issue 6): the rigid-link, spring-joint GP225 model against Pinocchio.
//!
//! The same chain and inertial data go to `tests/peers/pinocchio_mass_matrix.py` (Pinocchio's CRBA
//! on a model built joint by joint); its M(q) must equal robomach's to 1e-9 (relative to max |M|)
//! and the natural frequencies of (K = diag(k), M(q)) must agree to 0.1 % (the figure).
//! Needs `python3` with `pin` and `numpy`; without them the test is skipped, unless
//! `ROBOMACH_REQUIRE_PEERS=1` (set by `.ci/run`), which turns a missing peer into a failure.
#![allow(clippy::unwrap_used)]

use robomach::kinematics::axis_rotation;
use robomach::modal_analysis::modal_analysis;
use robomach::multibody_assembly::{DriveModel, RigidLinkAssembly};
use robomach::rigid_body_dynamics::{RigidBodyInertia, RobotInertia};
use robomach::robot::{Frame, Joints, NJ, Robot};
use serde_json::{Value, json};
use std::path::PathBuf;
use std::process::Command;

fn mat(m: &nalgebra::Matrix3<f64>) -> Value {
    json!([[m[(0, 0)], m[(0, 1)], m[(0, 2)]], [m[(1, 0)], m[(1, 1)], m[(1, 2)]], [m[(2, 0)], m[(2, 1)], m[(2, 2)]]])
}

fn vec3(v: &nalgebra::Vector3<f64>) -> Value {
    json!([v.x, v.y, v.z])
}

fn body(b: &RigidBodyInertia) -> (Value, Value, Value) {
    (json!(b.mass), vec3(&b.com), mat(&b.inertia))
}

/// The model as the peer script reads it. The controller mapping `theta = sign q + offset` is
/// folded into the joint placement (rotated by the offset) and the axis (times the sign), so the
/// peer's joint values are the controller values q.
fn spec(robot: &Robot, inertia: &RobotInertia, poses: &[Joints]) -> Value {
    let joints: Vec<Value> = (0..NJ)
        .map(|i| {
            let j = &robot.joints[i];
            let o = Frame::from(&j.origin);
            let axis = j.axis.into_inner();
            let r = o.r * axis_rotation(&axis, j.offset);
            let (m, c, inr) = body(&inertia.links[i]);
            json!({"name": j.name, "rotation": mat(&r), "translation": vec3(&o.p), "axis": vec3(&(axis * j.sign)),
                   "mass": m, "com": c, "inertia": inr})
        })
        .collect();
    let f = Frame::from(&robot.flange);
    let (m, c, inr) = body(&inertia.payload);
    json!({
        "joints": joints,
        "payload": {"flange_rotation": mat(&f.r), "flange_translation": vec3(&f.p), "mass": m, "com": c, "inertia": inr},
        "stiffness": robot.stiffness().as_slice(),
        "poses": poses.iter().map(|q| q.as_slice().to_vec()).collect::<Vec<_>>(),
    })
}

fn peer_available(python: &str) -> bool {
    Command::new(python).args(["-c", "import pinocchio, numpy"]).output().map(|o| o.status.success()).unwrap_or(false)
}

#[test]
fn rigid_link_gp225_matches_pinocchio() {
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    if !peer_available(&python) {
        if std::env::var("ROBOMACH_REQUIRE_PEERS").is_ok_and(|v| v == "1") {
            panic!("ROBOMACH_REQUIRE_PEERS=1 but `{python} -c 'import pinocchio, numpy'` fails: pip install pin numpy");
        }
        eprintln!("SKIPPED: Pinocchio (PyPI `pin`) not available to {python}; set ROBOMACH_REQUIRE_PEERS=1 to fail instead");
        return;
    }
    let robot = Robot::gp225();
    let inertia = RobotInertia::gp225(&robot);
    let deg = |v: [f64; 6]| Joints::from_fn(|i, _| v[i].to_radians());
    let poses = [
        deg([0.0, 30.0, 0.0, 0.0, -60.0, 0.0]), // `docs/data.md` oracle pose
        deg([23.0, -41.0, 57.0, 130.0, -77.0, 211.0]),
        deg([-150.0, 70.0, -80.0, -300.0, 110.0, -20.0]),
    ];
    let dir = std::env::temp_dir().join(format!("robomach-pinocchio-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("gp225-rigid.json");
    std::fs::write(&path, spec(&robot, &inertia, &poses).to_string()).unwrap();
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/peers/pinocchio_mass_matrix.py");
    let out = Command::new(&python).arg(&script).arg(&path).output().unwrap();
    std::fs::remove_dir_all(&dir).ok();
    assert!(out.status.success(), "peer script failed: {}", String::from_utf8_lossy(&out.stderr));
    let res: Value = serde_json::from_slice(&out.stdout).unwrap();
    let tcp = Frame { r: nalgebra::Matrix3::identity(), p: nalgebra::Vector3::new(0.0, 0.0, 0.3) };
    let asm = RigidLinkAssembly::new(&robot, &inertia, &tcp, DriveModel::BrakesLocked).unwrap();
    let mut worst_m = 0.0f64;
    let mut worst_f = 0.0f64;
    for (p, q) in poses.iter().enumerate() {
        let model = asm.model_at(q);
        let pm = &res["mass_matrices"][p];
        let scale = model.mass.amax();
        for i in 0..NJ {
            for j in 0..NJ {
                let v = pm[i][j].as_f64().unwrap();
                worst_m = worst_m.max((model.mass[(i, j)] - v).abs() / scale);
            }
        }
        let ours = modal_analysis(&model).unwrap().frequencies_hz;
        for (i, f) in ours.iter().enumerate() {
            let theirs = res["frequencies_hz"][p][i].as_f64().unwrap();
            worst_f = worst_f.max((f / theirs - 1.0).abs());
        }
        if p == 0 {
            eprintln!("oracle pose, robomach [Hz]: {ours:.4?}");
        }
    }
    eprintln!(
        "Pinocchio {}: max |dM| / max |M| = {worst_m:.2e}, max relative frequency difference = {worst_f:.2e}",
        res["pinocchio"]
    );
    assert!(worst_m < 1e-9, "mass matrix differs from Pinocchio's by {worst_m:.3e} (relative)");
    assert!(worst_f < 1e-3, "natural frequencies differ from Pinocchio's by {worst_f:.3e} (relative)");
}
