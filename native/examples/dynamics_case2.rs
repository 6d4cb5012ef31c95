//! Published case 2 (`docs/data.md` section 5: 10 mm end mill, a_p 10 mm, a_e 1.5 mm, climb, al7075-t6,
//! 2500 mm/min, 15,915 rpm) for 60 s on the GP225: the data for the MuJoCo comparison
//! (`bench/mujoco/compare.py`) and timings of the dynamic paths.
//!
//! `cargo run --release -p robomach --example dynamics_case2 -- OUT_DIR [--no-flexible]` writes
//! - `OUT_DIR/case2.json`: the fixed pose's bodies in the robot base (for the MJCF), joint axes,
//!   springs, dampers, the tool tip, the step, the 40 force samples per tooth period, our timings;
//! - `OUT_DIR/rust_deviation.f64`: our tool deviation at every step end (x, y, z little-endian f64),
//!
//! and prints the timings: the fixed-pose 60 s rigid-link run (exact transition and Newmark), the
//! controlled 12-DOF model, the flexible-link model, the whole path with pose updates, the
//! per-point harmonic steady state. Times are wall and process CPU (one thread).

use nalgebra::Vector3;
use robomach::frequency_response::ReceptanceWorkspace;
use robomach::harmonic_response::{HarmonicWorkspace, harmonics_for, model_periodic_response};
use robomach::multibody_assembly::{ComputedTorqueGains, DriveModel, RigidLinkAssembly};
use robomach::process_dynamics::{ProcessSettings, harmonic_process, simulate_process, tooth_period};
use robomach::quasi_static::{DeviationModel, PathSettings, poses_along_path};
use robomach::rigid_body_dynamics::{RobotInertia, bodies_in_base};
use robomach::robot::{Frame, Joints, Robot};
use robomach::time_integration::{Integrator, ModalTruncation, Scheme};
use std::io::Write;
use std::time::Instant;

#[path = "../benches/common/case2_path.rs"]
mod case2_path;
use case2_path::DURATION;

fn cpu_seconds() -> f64 {
    // utime + stime of this process from /proc/self/stat (Linux), in clock ticks of 1/100 s.
    std::fs::read_to_string("/proc/self/stat")
        .ok()
        .and_then(|s| {
            let rest = s.rsplit_once(')')?.1;
            let f: Vec<&str> = rest.split_whitespace().collect();
            Some((f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?) / 100.0)
        })
        .unwrap_or(f64::NAN)
}

fn timed<T>(f: impl FnOnce() -> T) -> (T, f64, f64) {
    let (w, c) = (Instant::now(), cpu_seconds());
    let r = f();
    (r, w.elapsed().as_secs_f64(), cpu_seconds() - c)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let out_dir = std::path::PathBuf::from(args.get(1).ok_or("usage: dynamics_case2 OUT_DIR [--no-flexible]")?);
    let flexible = !args.iter().any(|a| a == "--no-flexible");
    std::fs::create_dir_all(&out_dir)?;
    let robot = Robot::gp225();
    let cell = case2_path::case2_cell();
    let dm = DeviationModel::new(&robot, &cell)?;
    let op = case2_path::case2_forces();
    let h = tooth_period(&op) / 40.0;
    let steps = (DURATION / h).round() as usize;
    let home = Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians());
    let p0 = [case2_path::cl_point(0.0, 0.0, Vector3::x())];
    let pose0 = poses_along_path(&dm, &p0, &PathSettings { home, ..Default::default() })[0];
    let q0 = pose0.q;
    let ops = vec![Some(op.clone())];
    let rc = dm.cutting_frame(&p0[0], &ops).ok_or("cutting frame")?;
    let forces: Vec<Vector3<f64>> = (0..40).map(|k| rc * op.history.force(k)).collect();
    let inertia = RobotInertia::gp225(&robot);
    let tcp = Frame::from(&cell.tcp);
    let locked = RigidLinkAssembly::new(&robot, &inertia, &tcp, DriveModel::BrakesLocked)?;

    // 1. Fixed pose, 60 s, rigid links, locked drives (the MuJoCo-equivalent model).
    let mut dev = vec![0.0f64; 3 * steps];
    let run = |scheme: Scheme, model: &robomach::linearized_model::LinearizedModel, dev: &mut [f64]| {
        let mut integ = Integrator::new(model, h, scheme).expect("discretization");
        for k in 0..steps {
            integ.step(&forces[k % 40]);
            let d = integ.tool_deviation();
            dev[3 * k..3 * k + 3].copy_from_slice(d.as_slice());
        }
    };
    let (_, w_exact, c_exact) = timed(|| {
        let model = locked.model_at(&q0);
        run(Scheme::ExactTransition, &model, &mut dev)
    });
    let mut dev_nm = vec![0.0f64; 3 * steps];
    let (_, w_nm, c_nm) = timed(|| {
        let model = locked.model_at(&q0);
        run(Scheme::NewmarkAverageAcceleration, &model, &mut dev_nm)
    });
    let nm_diff = dev.iter().zip(&dev_nm).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    let dmax = dev.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let controlled = RigidLinkAssembly::new(&robot, &inertia, &tcp, DriveModel::ComputedTorque(ComputedTorqueGains::default()))?;
    let mut dev_c = vec![0.0f64; 3 * steps];
    let (_, w_ctl, c_ctl) = timed(|| {
        let model = controlled.model_at(&q0);
        run(Scheme::ExactTransition, &model, &mut dev_c)
    });
    println!(
        "case 2, 60 s = {steps} steps of {h:.4e} s (40 per tooth period), fixed pose q0 = {:?} deg",
        q0.map(f64::to_degrees).as_slice()
    );
    println!("rigid links, locked drives (6 DOF), exact transition: {w_exact:.3} s wall, {c_exact:.2} s CPU");
    println!(
        "rigid links, locked drives (6 DOF), Newmark         : {w_nm:.3} s wall, {c_nm:.2} s CPU; max |d_exact - d_newmark| = {:.2e} of max |d|",
        nm_diff / dmax
    );
    println!("rigid links, computed torque (12 DOF), exact        : {w_ctl:.3} s wall, {c_ctl:.2} s CPU");
    let mean = |d: &[f64], from: usize| {
        let n = (d.len() / 3 - from) as f64;
        let mut m = [0.0; 3];
        for k in from..d.len() / 3 {
            for i in 0..3 {
                m[i] += d[3 * k + i] / n;
            }
        }
        m
    };
    let last = steps - (1.0 / h) as usize;
    println!(
        "mean deviation over the last second [um]: locked {:?}, controlled {:?}",
        mean(&dev, last).map(|v| v * 1e6),
        mean(&dev_c, last).map(|v| v * 1e6)
    );

    // 2. Flexible links.
    let mut flex_report = serde_json::Value::Null;
    if flexible {
        let fa = case2_path::flexible_assembly(&robot, &inertia, &tcp);
        let model = fa.model_at(&q0);
        let mut dev_f = vec![0.0f64; 3 * steps];
        let (_, w_f, c_f) = timed(|| run(Scheme::ExactTransition, &model, &mut dev_f));
        println!(
            "flexible links ({} DOF, 4 CB modes per link), locked drives, exact: {w_f:.3} s wall, {c_f:.2} s CPU ({:.1}x real time)",
            model.n_dof(),
            DURATION / w_f
        );
        println!("  mean deviation over the last second [um]: {:?}", mean(&dev_f, last).map(|v| v * 1e6));
        let dmax_f = dev_f.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let mut truncated = vec![];
        for cutoff in [1000.0, 2500.0, 5000.0] {
            let mut dev_t = vec![0.0f64; 3 * steps];
            let ((n_kept, f_top), w_t, c_t) = timed(|| {
                let t = ModalTruncation::new(&model, cutoff).expect("modes");
                let mut integ = Integrator::new(&t.reduced, h, Scheme::ExactTransition).expect("discretization");
                for k in 0..steps {
                    let f = &forces[k % 40];
                    integ.step(f);
                    let d = t.tool_deviation(&integ, f);
                    dev_t[3 * k..3 * k + 3].copy_from_slice(d.as_slice());
                }
                (t.reduced.n_dof(), t.frequencies_hz.last().copied().unwrap_or(0.0))
            });
            let diff = dev_f.iter().zip(&dev_t).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max) / dmax_f;
            println!(
                "  modes <= {cutoff} Hz ({n_kept} of {}, highest {f_top:.0} Hz) + residual flexibility: {w_t:.3} s wall, {c_t:.2} s CPU ({:.0}x real time); max |d - d_full| = {:.3} % of max |d|",
                model.n_dof(),
                DURATION / w_t,
                diff * 100.0
            );
            truncated.push(
                serde_json::json!({"cutoff_hz": cutoff, "modes": n_kept, "wall_s": w_t, "cpu_s": c_t, "max_rel_diff": diff}),
            );
        }
        flex_report = serde_json::json!({"n_dof": model.n_dof(), "wall_s": w_f, "cpu_s": c_f, "truncated": truncated});
    }

    // 3. The whole 60 s path with pose updates: a zig-zag of 100 mm lines, 1.5 mm step-over,
    //    CL points every mm (`benches/common/case2_path.rs`, shared with the criterion bench);
    //    and the per-point harmonic steady state.
    let (dm, pts, poses, ops, quasi) = case2_path::path_case(&robot, &op);
    let settings = ProcessSettings::default();
    let (r, w_p, c_p) = timed(|| simulate_process(&dm, &locked, &pts, &poses, &ops, &quasi, &settings));
    let r = r?;
    println!(
        "path with pose updates ({} points, {:.1} s simulated, {} discretizations), rigid locked: {w_p:.3} s wall, {c_p:.2} s CPU",
        pts.len(),
        r.duration,
        r.discretizations
    );
    if flexible {
        // The same path with flexible links: the call `flexible_path_modal_1khz_60s` benchmarks
        // (modes <= 1 kHz + residual flexibility, re-computed after 2 mrad), one thread.
        let fa = case2_path::flexible_assembly(&robot, &inertia, &tcp);
        let fs = case2_path::flexible_path_settings();
        let (rf, w_f, c_f) = timed(|| simulate_process(&dm, &fa, &pts, &poses, &ops, &quasi, &fs));
        let rf = rf?;
        let sf = robomach::quasi_static::summarize(&rf.points, 1e-3, Default::default());
        let sr = robomach::quasi_static::summarize(&r.points, 1e-3, Default::default());
        println!(
            "path with pose updates, flexible links (modes <= 1 kHz, 2 mrad, {} discretizations): {w_f:.3} s wall, {c_f:.2} s CPU ({:.0}x real time by CPU); mean |mean deviation| {:.2} um vs rigid {:.2} um",
            rf.discretizations,
            rf.duration / c_f,
            sf.base.mean_norm * 1e6,
            sr.base.mean_norm * 1e6
        );
    }
    let (hres, w_h, c_h) = timed(|| harmonic_process(&dm, &locked, &pts, &poses, &ops, &quasi, &settings));
    let hres = hres?;
    println!(
        "harmonic steady state at every point ({} harmonics): {w_h:.3} s wall, {c_h:.2} s CPU (all threads)",
        harmonics_for(40)
    );
    let qs = robomach::quasi_static::summarize(&quasi, 1e-3, Default::default());
    let ts = robomach::quasi_static::summarize(&r.points, 1e-3, Default::default());
    let hs = robomach::quasi_static::summarize(&hres, 1e-3, Default::default());
    println!(
        "max |mean deviation| [um]: quasi-static {:.1}, time {:.1}, harmonic {:.1}; max |peak y| [um]: quasi-static bound {:.1}, time {:.1}, harmonic {:.1}",
        qs.base.max_norm * 1e6,
        ts.base.max_norm * 1e6,
        hs.base.max_norm * 1e6,
        qs.base.max_abs.y * 1e6,
        ts.base.max_abs.y * 1e6,
        hs.base.max_abs.y * 1e6
    );
    // One point's harmonic solution alone (the "much faster" figure against 60 s of time steps).
    let model0 = locked.model_at(&q0);
    let (mut rw, mut hw) = (ReceptanceWorkspace::new(6), HarmonicWorkspace::default());
    let (res0, w_1, _) =
        timed(|| model_periodic_response(&model0, &forces, tooth_period(&op), harmonics_for(40), &mut rw, &mut hw));
    let res0 = res0?;
    println!(
        "harmonic steady state at q0: {:.1} us; mean {:?} um, ripple {:?} um (time simulation, last period mean {:?} um)",
        w_1 * 1e6,
        (res0.stats.mean * 1e6).as_slice(),
        (res0.ripple * 1e6).as_slice(),
        mean(&dev, steps - 40).map(|v| v * 1e6)
    );

    // MJCF data at the fixed pose.
    let f = locked.chain().frames(&q0);
    let bodies = bodies_in_base(&f, &inertia);
    let tip = locked.chain().tool_pose(&q0, &tcp).p;
    let json = serde_json::json!({
        "step": h,
        "steps": steps,
        "forces": forces.iter().map(|v| [v.x, v.y, v.z]).collect::<Vec<_>>(),
        "joint_points": (0..6).map(|i| f.joint[i].p.as_slice().to_vec()).collect::<Vec<_>>(),
        "joint_axes": (0..6).map(|i| f.axis[i].as_slice().to_vec()).collect::<Vec<_>>(),
        "stiffness": robot.stiffness().as_slice().to_vec(),
        "damping": robot.joints.iter().map(|j| j.damping).collect::<Vec<_>>(),
        "bodies": bodies.iter().map(|b| serde_json::json!({
            "mass": b.mass, "com": b.com.as_slice().to_vec(),
            "inertia": [b.inertia[(0,0)], b.inertia[(1,1)], b.inertia[(2,2)], b.inertia[(0,1)], b.inertia[(0,2)], b.inertia[(1,2)]]
        })).collect::<Vec<_>>(),
        "tool_tip": tip.as_slice().to_vec(),
        "rust_exact_wall_s": w_exact, "rust_exact_cpu_s": c_exact,
        "rust_newmark_wall_s": w_nm, "rust_newmark_cpu_s": c_nm,
        "rust_controlled_wall_s": w_ctl,
        "flexible": flex_report,
        "path_wall_s": w_p, "harmonic_path_wall_s": w_h,
    });
    std::fs::write(out_dir.join("case2.json"), serde_json::to_string_pretty(&json)?)?;
    let mut file = std::io::BufWriter::new(std::fs::File::create(out_dir.join("rust_deviation.f64"))?);
    for v in &dev {
        file.write_all(&v.to_le_bytes())?;
    }
    file.flush()?;
    Ok(())
}
