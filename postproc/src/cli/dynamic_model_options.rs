//! The options `robomach modes` and `robomach frf` share: which job, which pose, and overrides
//! of the job's `[dynamics]`; and the model at that pose they describe.

use crate::cli::{load_job, parse_list};
use crate::inputs::dynamics::{DynamicsSettings, LinkModel, parse_drives, parse_links};
use crate::inputs::job_inputs::load_user_links;
use crate::pipeline::modal::{PoseModel, pose_model};
use robomach::multibody_assembly::{ComputedTorqueGains, DriveModel};
use robomach::robot::{Frame, Joints, Robot};
use std::path::PathBuf;

/// How the dynamic model is built (the options both commands share). The model is the job's
/// `[dynamics]` (or the defaults without a job), with the options given here replacing its keys.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ModelOptions {
    /// Take robot, tool and `[dynamics]` from this job file (default: the GP225 preset, tool 300 mm).
    pub job: Option<PathBuf>,
    /// Controller joint values [deg], comma-separated.
    pub q_deg: String,
    /// "brakes" (or "locked") or "computed-torque" (Eq. 12-13).
    pub drives: Option<String>,
    /// Computed-torque loop bandwidth [Hz].
    pub bandwidth_hz: Option<f64>,
    /// "rigid" or "flexible" (GP225 beam-link estimates reduced by Craig-Bampton).
    pub links: Option<String>,
    /// Fixed-interface modes kept per flexible link.
    pub link_modes: Option<usize>,
}

/// The job's (or the default) `[dynamics]` with the command-line options applied.
fn model_settings(opts: &ModelOptions, base: DynamicsSettings) -> Result<DynamicsSettings, String> {
    let mut s = base;
    let (modes, zeta) = match s.links {
        LinkModel::Flexible { modes, damping_ratio } => (modes, damping_ratio),
        LinkModel::Rigid => (4, 0.02),
    };
    if opts.links.is_some() || opts.link_modes.is_some() {
        let word = opts.links.as_deref().unwrap_or(if s.links == LinkModel::Rigid { "rigid" } else { "flexible" });
        s.links = parse_links(word, opts.link_modes.unwrap_or(modes), zeta).map_err(|e| format!("--links/--link-modes: {e}"))?;
    }
    if opts.drives.is_some() || opts.bandwidth_hz.is_some() {
        let (bw, dr, word) = match s.drives {
            DriveModel::ComputedTorque(g) => (g.bandwidth_hz, g.damping_ratio, "computed-torque"),
            _ => (ComputedTorqueGains::default().bandwidth_hz, ComputedTorqueGains::default().damping_ratio, "brakes"),
        };
        let word = opts.drives.as_deref().unwrap_or(word);
        s.drives =
            parse_drives(word, opts.bandwidth_hz.unwrap_or(bw), dr).map_err(|e| format!("--drives/--bandwidth-hz: {e}"))?;
    }
    Ok(s)
}

/// Builds the model described by `opts` ([`pose_model`]) at its pose.
pub fn load_pose_model(opts: &ModelOptions) -> Result<PoseModel, String> {
    let (robot, tcp, base) = match &opts.job {
        Some(p) => {
            let j = load_job(p)?;
            (j.robot, Frame::from(&j.cell.tcp), j.dynamics)
        }
        None => (Robot::gp225(), Frame::from(&robomach::cell::tcp_along_flange_z(0.3)), DynamicsSettings::default()),
    };
    let settings = model_settings(opts, base)?;
    let qd = parse_list::<6>("--q-deg", &opts.q_deg, "deg")?;
    let q = Joints::from_fn(|i, _| qd[i].to_radians());
    let user_links = load_user_links(&settings)?;
    pose_model(&robot, &tcp, &settings, &user_links, &q, &opts.q_deg)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn opts() -> ModelOptions {
        ModelOptions { job: None, q_deg: "0,30,0,0,-60,0".into(), ..Default::default() }
    }

    #[test]
    fn bad_options_are_named() {
        let e = load_pose_model(&ModelOptions { drives: Some("brake".into()), ..opts() }).unwrap_err();
        assert!(e.contains("--drives") && e.contains("brake"), "{e}");
        let e = load_pose_model(&ModelOptions { links: Some("soft".into()), ..opts() }).unwrap_err();
        assert!(e.contains("--links"), "{e}");
        let e = load_pose_model(&ModelOptions { links: Some("flexible".into()), link_modes: Some(0), ..opts() }).unwrap_err();
        assert!(e.contains("--link-modes") && e.contains("1 to 50"), "{e}");
        let e = load_pose_model(&ModelOptions { q_deg: "0,200,0,0,0,0".into(), ..opts() }).unwrap_err();
        assert!(e.contains("outside the joint limits"), "{e}");
        let dir = std::env::temp_dir().join(format!("robomach-frf-bad-{}", std::process::id()));
        let sweep = crate::pipeline::modal::Sweep { f_min_hz: 10.0, f_max_hz: 1.0, points: 10, log: false };
        let e = crate::cli::frf::run(&opts(), &sweep, &dir).unwrap_err();
        assert!(e.contains("frequency range"), "{e}");
    }
}
