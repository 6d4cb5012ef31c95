//! Joint compliances from the dimension errors of straight machining passes, with constant
//! offsets as nuisance terms.
//!
//! A pass (like the validation passes of `docs/data.md` section 5) is cut at one pose `q` with a
//! mean cutting force `F` on the tool [N, base frame] (the caller computes it with the Eq. 14
//! model of `milling_forces`, the tool being far stiffer than the arm and the arm following the
//! mean force: `docs/model.md` section 4, "Statics or dynamics?"). After the pass, errors are
//! measured along unit directions `d` (M1: perpendicular to the feed at the wall; M2: along the
//! tool axis). The model of each measurement (Eq. 10-11, first order) is
//!
//! ```text
//! e = d . (sum_i J_v,i (J_i^T [F; 0]) c_i) + b_g        [m]
//! ```
//!
//! with `b_g` an unknown constant of the measurement's offset group `g` (tool runout, wear, probe
//! zero: one per measured direction in a real cell), estimated jointly. The estimator, the
//! covariance and the identifiability report are those of
//! [`compliance_identification`](super::compliance_identification), with the offsets projected
//! out of the identifiability analysis: passes with the tool always vertical and horizontal
//! forces pin only one or two combinations of the six compliances, and the fit says so (warnings,
//! [`Identifiability::identified_combinations`](super::compliance_identification::Identifiability))
//! instead of over-fitting; a prior ([`IdentificationOptions::prior_log_sigma`]) keeps the rest
//! near nominal with an honest uncertainty.
//!
//! Sign convention: `e` is the displacement of the tool along `d` plus the offset; pick `d` so
//! that its sign matches the measured error (for M1 a wall normal pointing out of the material
//! makes a tool pushed away from the wall, which leaves material, a positive error).
//!
//! API: [`MachiningPass`], [`PassMeasurement`], [`identify_from_passes`] -> [`ComplianceFit`];
//! [`pass_sensitivity`], [`predict_pass`].

use super::CalibrationError;
use super::compliance_identification::{ComplianceFit, IdentificationOptions, Observation, WarningKind, fit_observations};
use crate::kinematics::Chain;
use crate::robot::{Frame, Joints, NJ};
use nalgebra::{Matrix6, Vector3};

/// One measured error of a pass.
#[derive(Debug, Clone, PartialEq)]
pub struct PassMeasurement {
    /// Unit direction of the measurement in the base frame.
    pub direction: Vector3<f64>,
    /// Measured error [m].
    pub value: f64,
    /// Its standard deviation [m] (> 0).
    pub sigma: f64,
    /// Offset group (0-based): measurements sharing a constant offset (e.g. 0 = M1, 1 = M2).
    pub offset_group: usize,
    /// Label, e.g. "M1".
    pub label: String,
}

/// One straight pass: pose, mean cutting force and its measured errors.
#[derive(Debug, Clone, PartialEq)]
pub struct MachiningPass {
    /// Controller joint values during the pass (at the measured spot) [rad].
    pub q: Joints,
    /// Flange -> tool tip [m].
    pub tcp: Frame,
    /// Mean cutting force on the tool, base frame [N].
    pub force: Vector3<f64>,
    /// The measured errors of this pass.
    pub measurements: Vec<PassMeasurement>,
    /// Pose group / robot configuration label (for leave-one-group-out).
    pub group: String,
}

/// `d e / d c_i` of a measurement along `direction` [m per rad/(N m)] (module doc).
pub fn pass_sensitivity(chain: &Chain, q: &Joints, tcp: &Frame, force: &Vector3<f64>, direction: &Vector3<f64>) -> [f64; NJ] {
    let mut jac = Matrix6::zeros();
    chain.tool_jacobian(q, tcp, &mut jac);
    std::array::from_fn(|i| {
        let jv = jac.fixed_view::<3, 1>(0, i);
        jv.dot(direction) * jv.dot(force)
    })
}

/// Predicted errors of a pass [m] (measurement order) for compliances `c` and offsets `b`
/// (missing offsets count as 0).
pub fn predict_pass(chain: &Chain, pass: &MachiningPass, compliance: &Joints, offsets: &[f64]) -> Vec<f64> {
    pass.measurements
        .iter()
        .map(|m| {
            let s = pass_sensitivity(chain, &pass.q, &pass.tcp, &pass.force, &m.direction);
            (0..NJ).map(|i| s[i] * compliance[i]).sum::<f64>() + offsets.get(m.offset_group).copied().unwrap_or(0.0)
        })
        .collect()
}

/// Check and convert passes to observations; returns them and the number of offset groups.
pub(crate) fn pass_observations(chain: &Chain, passes: &[MachiningPass]) -> Result<(Vec<Observation>, usize), CalibrationError> {
    let mut out = Vec::new();
    let mut n_offsets = 0;
    for (k, p) in passes.iter().enumerate() {
        let name = || format!("pass {} (group '{}')", k + 1, p.group);
        let finite = p.q.iter().chain(p.tcp.p.iter()).chain(p.tcp.r.iter()).chain(p.force.iter()).all(|v| v.is_finite());
        if !finite {
            return Err(CalibrationError(format!("{}: the pose, TCP or force has a non-finite value", name())));
        }
        if p.measurements.is_empty() {
            return Err(CalibrationError(format!("{}: no measured error", name())));
        }
        for m in &p.measurements {
            if !(m.direction.iter().all(|v| v.is_finite()) && (m.direction.norm() - 1.0).abs() < 1e-6) {
                return Err(CalibrationError(format!(
                    "{}, {}: the direction must be a unit vector, got {:?}",
                    name(),
                    m.label,
                    m.direction
                )));
            }
            if !m.value.is_finite() {
                return Err(CalibrationError(format!("{}, {}: the measured error is not a finite number", name(), m.label)));
            }
            if !(m.sigma.is_finite() && m.sigma > 0.0) {
                return Err(CalibrationError(format!(
                    "{}, {}: the standard deviation must be finite and > 0, got {}",
                    name(),
                    m.label,
                    m.sigma
                )));
            }
            n_offsets = n_offsets.max(m.offset_group + 1);
            out.push(Observation {
                sensitivity: pass_sensitivity(chain, &p.q, &p.tcp, &p.force, &m.direction),
                offset: Some(m.offset_group),
                value: m.value,
                sigma: m.sigma,
            });
        }
    }
    Ok((out, n_offsets))
}

/// The advice of a pass warning: passes cannot add moments or move the TCP.
pub(crate) fn pass_advice(joint: usize, kind: WarningKind) -> String {
    let n = joint + 1;
    match kind {
        WarningKind::DrivenToBound => {
            "check the signs of the measured errors, their directions and the cutting forces".to_string()
        }
        WarningKind::AbsorbedByOffsets => format!(
            "its effect is (nearly) the same in every pass, so the constant offsets take it: cut passes where joint {n} is loaded \
             differently, or identify it from load tests"
        ),
        _ => format!(
            "passes with these postures and forces cannot pin joint {n}: identify it from static load tests \
             (compliance_identification), add passes at other postures and feed directions, or rely on the prior"
        ),
    }
}

/// Identify the joint compliances and the offsets (one per offset group, reported in
/// [`ComplianceFit::offsets`] [m]) from machining passes (module doc).
pub fn identify_from_passes(
    chain: &Chain,
    passes: &[MachiningPass],
    options: &IdentificationOptions,
) -> Result<ComplianceFit, CalibrationError> {
    if passes.is_empty() {
        return Err(CalibrationError("no machining passes".into()));
    }
    let (obs, n_offsets) = pass_observations(chain, passes)?;
    fit_observations(&obs, n_offsets, options, &pass_advice)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::calibration::TestRng;
    use crate::calibration::compliance_identification::tests::{exact_displacement, gp225, true_compliance};
    use crate::inverse_kinematics::{IkSolutions, IkSolver};
    use crate::kinematics::axis_rotation;
    use crate::robot::Robot;
    use nalgebra::{Matrix3, Vector6};

    /// Passes with the tool pointing down (base -z) at TCP positions `positions`, feed along
    /// `feed` (horizontal unit), the tool turned by `spin` about its axis; forces of a side-milling
    /// cut in (feed, wall normal, axis) with random magnitudes; M1 along the wall normal (group
    /// 0), M2 along the tool axis (group 1). Errors from the exact deflection + offsets + noise.
    pub(crate) fn simulated_passes(
        positions: &[Vector3<f64>],
        feeds: &[Vector3<f64>],
        spin: &[f64],
        c_true: &Joints,
        offsets: [f64; 2],
        noise: f64,
        rng: &mut TestRng,
    ) -> Vec<MachiningPass> {
        let robot = Robot::gp225();
        let chain = Chain::new(&robot);
        let solver = IkSolver::new(&robot).unwrap_or_else(|e| panic!("{e}"));
        let tcp = Frame { r: Matrix3::identity(), p: Vector3::new(0.0, 0.0, 0.3) };
        let mut sols = IkSolutions::default();
        let mut out = Vec::new();
        for (g, (p, f)) in positions.iter().zip(feeds).enumerate() {
            for &s in spin {
                let down = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0) * axis_rotation(&Vector3::z(), s);
                let flange = Frame { r: down, p: *p }.compose(&tcp.inverse());
                solver.solve(&flange, 0.05, &mut sols);
                let Some(sol) = sols.as_slice().iter().find(|x| !x.configuration.back && !x.configuration.elbow_down) else {
                    panic!("pose {p:?} unreachable");
                };
                let axis = Vector3::new(0.0, 0.0, 1.0); // tip toward spindle
                let normal = axis.cross(f);
                let force = f * rng.range(-250.0, -80.0) + normal * rng.range(150.0, 600.0) + axis * rng.range(-60.0, 60.0);
                let w = Vector6::new(force.x, force.y, force.z, 0.0, 0.0, 0.0);
                let d = exact_displacement(&chain, &sol.q, &tcp, &w, c_true).fixed_rows::<3>(0).into_owned();
                let m = |dir: Vector3<f64>, group: usize, label: &str, rng: &mut TestRng| PassMeasurement {
                    direction: dir,
                    value: dir.dot(&d) + offsets[group] + noise * rng.normal(),
                    sigma: noise,
                    offset_group: group,
                    label: label.to_string(),
                };
                let measurements = vec![m(normal, 0, "M1", rng), m(axis, 1, "M2", rng)];
                out.push(MachiningPass { q: sol.q, tcp, force, measurements, group: format!("config {}", g + 1) });
            }
        }
        out
    }

    #[test]
    fn calibration_pass_sensitivity_matches_load_test_sensitivity() {
        // Oracle: the load-test sensitivity (full twist) projected on d.
        let (chain, _) = gp225();
        let q = Joints::from_fn(|i, _| [5.0f64, 25.0, -5.0, 10.0, -60.0, 20.0][i].to_radians());
        let tcp = Frame { r: Matrix3::identity(), p: Vector3::new(0.0, 0.0, 0.3) };
        let f = Vector3::new(-120.0, 400.0, 30.0);
        let d = Vector3::new(0.6, 0.8, 0.0);
        let s = pass_sensitivity(&chain, &q, &tcp, &f, &d);
        let full = crate::calibration::compliance_identification::load_test_sensitivity(
            &chain,
            &q,
            &tcp,
            &Vector6::new(f.x, f.y, f.z, 0.0, 0.0, 0.0),
        );
        for i in 0..NJ {
            let o = full.fixed_view::<3, 1>(0, i).dot(&d);
            assert!((s[i] - o).abs() <= 1e-12 * o.abs().max(1e-12));
        }
    }

    fn spread_positions() -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
        let mut pos = Vec::new();
        let mut feed = Vec::new();
        for (k, x) in [1.5, 1.8, 2.1, 2.4].iter().enumerate() {
            for (j, y) in [-0.6, 0.0, 0.6].iter().enumerate() {
                for z in [0.5, 0.9] {
                    pos.push(Vector3::new(*x, *y, z));
                    let a = 0.7 * (k * 3 + j) as f64;
                    feed.push(Vector3::new(a.cos(), a.sin(), 0.0));
                }
            }
        }
        (pos, feed)
    }

    #[test]
    fn calibration_passes_recover_known_stiffness_and_offsets() {
        // Passes spread over the workspace, several feed directions and tool spins, so that all
        // six joints are seen; M1/M2 offsets of +25 um / -15 um, 3 um noise.
        let (chain, c0) = gp225();
        let c_true = true_compliance(&c0);
        let (pos, feed) = spread_positions();
        let offsets = [25e-6, -15e-6];
        let options = IdentificationOptions::from_stiffness(&c0.map(|c| 1.0 / c));
        for seed in 1..=4u64 {
            let mut rng = TestRng::new(seed);
            let passes = simulated_passes(&pos, &feed, &[0.0, 1.2, 2.4], &c_true, offsets, 3e-6, &mut rng);
            let fit = identify_from_passes(&chain, &passes, &options).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(fit.offsets.len(), 2);
            for g in 0..2 {
                let z = (fit.offsets[g] - offsets[g]) / fit.offset_std[g];
                assert!(z.abs() < 3.0, "seed {seed} offset {g}: {} +- {}", fit.offsets[g], fit.offset_std[g]);
            }
            for i in 0..NJ {
                if fit.identifiability.identified[i] {
                    let z = (fit.compliance[i] - c_true[i]) / fit.std[i];
                    assert!(
                        z.abs() < 3.0,
                        "seed {seed} joint {}: {:e} +- {:e} vs {:e}",
                        i + 1,
                        fit.compliance[i],
                        fit.std[i],
                        c_true[i]
                    );
                }
            }
            // the joints that carry the deflection (2, 3 and the wrist 4-5) are identified
            assert!(fit.identifiability.identified_combinations >= 4, "seed {seed}: {:?}", fit.identifiability.singular_values);
            // joints not identified are named
            for i in 0..NJ {
                assert_eq!(
                    fit.identifiability.identified[i],
                    !fit.warnings.iter().any(|w| w.joint == i + 1),
                    "seed {seed}: {:?}",
                    fit.warnings
                );
            }
        }
    }

    #[test]
    fn calibration_table5_like_passes_pin_few_combinations_and_say_so() {
        // Four configurations like data.md section 5 (motion along y or x, R_Z 0 / -30 / 60 deg),
        // one cell position each, tool vertical: the data pin only a few combinations. The fit
        // with a prior must say so and stay consistent with the truth within its uncertainty.
        let (chain, c0) = gp225();
        let c_true = true_compliance(&c0);
        let base = Vector3::new(1.9, 0.0, 0.75);
        let pos = [base, base, base, base];
        let y = Vector3::new(0.0, 1.0, 0.0);
        let x = Vector3::new(1.0, 0.0, 0.0);
        let feeds = [y, x, y, x];
        let options = IdentificationOptions::from_stiffness(&c0.map(|c| 1.0 / c)).with_prior(0.7);
        let mut rng = TestRng::new(21);
        let mut passes = Vec::new();
        for (g, spin) in [0.0f64, 0.0, -30.0, 60.0].iter().enumerate() {
            let mut p = simulated_passes(
                &pos[g..g + 1],
                &feeds[g..g + 1],
                &[spin.to_radians()],
                &c_true,
                [20e-6, -10e-6],
                5e-6,
                &mut rng,
            );
            for _ in 0..4 {
                p.extend(simulated_passes(
                    &pos[g..g + 1],
                    &feeds[g..g + 1],
                    &[spin.to_radians()],
                    &c_true,
                    [20e-6, -10e-6],
                    5e-6,
                    &mut rng,
                ));
            }
            for q in &mut p {
                q.group = format!("config {}", g + 1);
            }
            passes.extend(p);
        }
        let fit = identify_from_passes(&chain, &passes, &options).unwrap_or_else(|e| panic!("{e}"));
        let id = &fit.identifiability;
        // Oracle (derived): the tool is vertical at one TCP position in the x-z plane of the base
        // (q1 = 0, q4 = 0 or pi); the spins change only q6. With the TCP on the J6 axis and no
        // moment, joint 6 is neither loaded nor observed. The errors measure entries of the
        // translational compliance C = sum_i c_i Jv_i Jv_i^T at that one pose (forces and the
        // measured directions span x, y and z over the two feed directions, and the random force
        // magnitudes separate C from the constant offsets). Jv_1 (axis vertical) and Jv_4 (axis
        // along the forearm) both point along y, so c1 and c4 enter only through C_yy, as one sum;
        // Jv_2, Jv_3, Jv_5 lie in the x-z plane and their three outer products span the symmetric
        // 2x2 x-z block. Hence four combinations are pinned and two are null: joint 6 alone, and a
        // mix of joints 1 and 4 only.
        assert_eq!(id.identified_combinations, 4, "{:?}", id.singular_values);
        assert_eq!(id.singular_values.iter().filter(|&&s| s == 0.0).count(), 2, "{:?}", id.singular_values);
        let v = &id.right_singular_vectors;
        for j in 4..NJ {
            for i in [1, 2, 4] {
                assert!(v[(i, j)].abs() < 1e-6, "null vector {j} has weight {} on joint {}", v[(i, j)], i + 1);
            }
        }
        assert!((4..NJ).any(|j| v[(5, j)].abs() > 0.999), "one null direction is joint 6 alone: {v}");
        assert!((4..NJ).any(|j| v[(0, j)].abs() > 0.1 && v[(3, j)].abs() > 0.1), "the other mixes joints 1 and 4: {v}");
        assert!(!id.all_identified() && id.condition_number > 100.0, "cond {}", id.condition_number);
        assert!(fit.warnings.len() >= 3, "{:?}", fit.warnings);
        assert!(fit.warnings.iter().all(|w| w.message.contains("prior") || w.kind == WarningKind::DrivenToBound));
        for i in 0..NJ {
            let z = (fit.compliance[i].ln() - c_true[i].ln()) / fit.relative_std[i];
            assert!(z.abs() < 3.0, "joint {}: log error {z} sigma", i + 1);
        }
        // without a prior the same data are an error-free fit but flag the unidentified joints
        let free = identify_from_passes(&chain, &passes, &IdentificationOptions::from_stiffness(&c0.map(|c| 1.0 / c)))
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(free.warnings.len() >= 3);
        assert!(free.std.iter().any(|s| s.is_infinite() || *s > c0.max()));
    }

    #[test]
    fn calibration_pass_input_errors() {
        let (chain, c0) = gp225();
        let options = IdentificationOptions::from_stiffness(&c0.map(|c| 1.0 / c));
        let (pos, feed) = spread_positions();
        let mut rng = TestRng::new(2);
        let passes = simulated_passes(&pos[..6], &feed[..6], &[0.0], &c0, [0.0, 0.0], 3e-6, &mut rng);
        let mut bad = passes.clone();
        bad[2].measurements[1].direction = Vector3::new(0.0, 0.0, 2.0);
        let e = identify_from_passes(&chain, &bad, &options).err().map(|e| e.0).unwrap_or_default();
        assert!(e.contains("pass 3") && e.contains("M2") && e.contains("unit vector"), "{e}");
        let mut bad = passes.clone();
        bad[0].measurements[0].sigma = -1.0;
        assert!(identify_from_passes(&chain, &bad, &options).is_err());
        // 6 passes x 2 = 12 measurements >= 8 parameters: fine; 3 passes: too few
        assert!(identify_from_passes(&chain, &passes, &options).is_ok());
        let e = identify_from_passes(&chain, &passes[..3], &options).err().map(|e| e.0).unwrap_or_default();
        assert!(e.contains("too few measurements") && e.contains("2 offsets"), "{e}");
    }
}
