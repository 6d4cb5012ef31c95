//! The job's dynamic model (`[dynamics]`): which links (rigid, or the GP225 link estimates as
//! Craig-Bampton superelements), which drives (brakes, or computed torque with PD on the
//! motor-side positions, Eq. 12-13) and how the time simulation runs (modal cut-off, steps per
//! tooth period). [`build_dynamic_model`] is the one place that turns these settings into a model:
//! `robomach simulate --dynamic`, `robomach modes` and `robomach frf` all call it.
//!
//! ```toml
//! [dynamics]
//! links = "flexible"          # or "rigid" (default)
//! link_modes = 4              # fixed-interface modes per flexible link (1..50)
//! link_damping_ratio = 0.02   # modal damping of the link modes (Eq. 8)
//! drives = "computed-torque"  # or "brakes" (default; motor sides held)
//! bandwidth_hz = 20           # computed-torque loop bandwidth
//! loop_damping_ratio = 1.0    # computed-torque error-dynamics damping ratio
//! modal_cutoff_hz = 1000      # time simulation in the modes below (+ residual flexibility); inf: all
//! steps_per_tooth = 40        # time steps (force step averages) per tooth period, dynamic runs
//! rediscretize_mrad = 2       # time simulation: new model when a joint moved this far (1; flexible 2)
//! ```

use crate::diagnostics::locate;
use robomach::craig_bampton::CraigBamptonOptions;
use robomach::fe::gp225_links::gp225_link_estimates;
use robomach::linearized_model::LinearizedModel;
use robomach::multibody_assembly::{
    ComputedTorqueGains, DriveModel, FlexibleLinkAssembly, RigidLinkAssembly, flexible_links_from_estimates,
};
use robomach::process_dynamics::{ModelAtPose, ProcessSettings};
use robomach::rigid_body_dynamics::RobotInertia;
use robomach::robot::{Frame, Joints, Robot};
use serde::Deserialize;
use toml::Spanned;

/// Beam elements per flexible link of the GP225 estimates.
pub const BEAM_ELEMENTS: usize = 8;
/// Default modal cut-off of the time simulation with flexible links [Hz]: the tooth-passing
/// response lives far below the link modes above it, which respond quasi-statically (residual
/// flexibility); measured against the full model in `robomach::process_dynamics` tests.
pub const FLEXIBLE_MODAL_CUTOFF_HZ: f64 = 1000.0;
/// Default re-discretization threshold of the time simulation with flexible links [rad] (their
/// model costs a rebuild and an eigen-solution; the error against every point is measured in
/// `robomach::process_dynamics` tests: 7e-4 of the mean, about that of rigid links at 2 mrad).
pub const FLEXIBLE_REDISCRETIZE_RAD: f64 = 2e-3;

/// `[dynamics]` as written (values carry their place in the file for the error messages).
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct DynamicsSpec {
    /// "rigid" (default) or "flexible".
    pub links: Option<Spanned<String>>,
    /// Fixed-interface modes per flexible link (default 4).
    pub link_modes: Option<Spanned<i64>>,
    /// Modal damping ratio of the flexible links' modes (default 0.02).
    pub link_damping_ratio: Option<Spanned<f64>>,
    /// "brakes" (default; also "locked") or "computed-torque".
    pub drives: Option<Spanned<String>>,
    /// Computed-torque loop bandwidth [Hz] (default 20).
    pub bandwidth_hz: Option<Spanned<f64>>,
    /// Computed-torque error-dynamics damping ratio (default 1).
    pub loop_damping_ratio: Option<Spanned<f64>>,
    /// Time simulation: modes kept [Hz] (default: 1000 with flexible links, all with rigid ones).
    pub modal_cutoff_hz: Option<Spanned<f64>>,
    /// Time steps per tooth period of the dynamic runs (default: the operation's samples_per_period).
    pub steps_per_tooth: Option<Spanned<i64>>,
    /// Time simulation: re-discretize when a joint moved this far [mrad] (default 1; flexible 2).
    pub rediscretize_mrad: Option<Spanned<f64>>,
}

/// The links of the model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LinkModel {
    /// Rigid links (GP225 inertial estimates).
    Rigid,
    /// The GP225 link estimates as Craig-Bampton superelements.
    Flexible {
        /// Fixed-interface modes per link.
        modes: usize,
        /// Modal damping ratio of those modes.
        damping_ratio: f64,
    },
}

/// Validated `[dynamics]` settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DynamicsSettings {
    /// Links.
    pub links: LinkModel,
    /// Drives.
    pub drives: DriveModel,
    /// Modal cut-off of the time simulation [Hz] (`None`: the default for the links, see
    /// [`DynamicsSettings::time_modal_cutoff_hz`]).
    pub modal_cutoff_hz: Option<f64>,
    /// Steps per tooth period of dynamic runs (`None`: the operation's force samples).
    pub steps_per_tooth: Option<usize>,
    /// Re-discretization threshold of the time simulation [rad] (`None`: the default for the links).
    pub rediscretize_joint_change: Option<f64>,
}

impl Default for DynamicsSettings {
    /// Rigid links, brakes held (the quasi-static model's assumptions).
    fn default() -> Self {
        DynamicsSettings {
            links: LinkModel::Rigid,
            drives: DriveModel::BrakesLocked,
            modal_cutoff_hz: None,
            steps_per_tooth: None,
            rediscretize_joint_change: None,
        }
    }
}

impl DynamicsSettings {
    /// The modal cut-off the time simulation uses: the given one; else 1 kHz with flexible links
    /// and the full model with rigid ones.
    pub fn time_modal_cutoff_hz(&self) -> Option<f64> {
        match (self.modal_cutoff_hz, self.links) {
            (Some(c), _) => Some(c),
            (None, LinkModel::Flexible { .. }) => Some(FLEXIBLE_MODAL_CUTOFF_HZ),
            (None, LinkModel::Rigid) => None,
        }
    }

    /// The time simulation's settings: modal cut-off and re-discretization threshold (given, or
    /// the defaults for the links), the rest [`ProcessSettings::default`].
    pub fn process_settings(&self) -> ProcessSettings {
        let d = ProcessSettings::default();
        let thr = match (self.rediscretize_joint_change, self.links) {
            (Some(t), _) => t,
            (None, LinkModel::Flexible { .. }) => FLEXIBLE_REDISCRETIZE_RAD,
            (None, LinkModel::Rigid) => d.rediscretize_joint_change,
        };
        ProcessSettings { modal_cutoff_hz: self.time_modal_cutoff_hz(), rediscretize_joint_change: thr, ..d }
    }
}

/// Parse a links word: "rigid" or "flexible" (with `modes` modes, damping `zeta`).
pub fn parse_links(s: &str, modes: usize, zeta: f64) -> Result<LinkModel, String> {
    match s {
        "rigid" => Ok(LinkModel::Rigid),
        "flexible" => {
            if !(1..=50).contains(&modes) {
                return Err(format!("link modes: expected 1 to 50, got {modes}"));
            }
            if !(zeta.is_finite() && (0.0..1.0).contains(&zeta)) {
                return Err(format!("link damping ratio: expected 0 <= zeta < 1, got {zeta}"));
            }
            Ok(LinkModel::Flexible { modes, damping_ratio: zeta })
        }
        other => Err(format!("expected \"rigid\" or \"flexible\", got \"{other}\"")),
    }
}

/// Parse a drives word: "brakes" (or "locked") or "computed-torque" (bandwidth [Hz], damping ratio).
pub fn parse_drives(s: &str, bandwidth_hz: f64, damping_ratio: f64) -> Result<DriveModel, String> {
    match s {
        "brakes" | "locked" => Ok(DriveModel::BrakesLocked),
        "computed-torque" => {
            if !(bandwidth_hz.is_finite() && bandwidth_hz > 0.0) {
                return Err(format!("bandwidth: expected a positive number of Hz, got {bandwidth_hz}"));
            }
            if !(damping_ratio.is_finite() && damping_ratio > 0.0) {
                return Err(format!("loop damping ratio: expected a positive number, got {damping_ratio}"));
            }
            Ok(DriveModel::ComputedTorque(ComputedTorqueGains { bandwidth_hz, damping_ratio }))
        }
        other => Err(format!("expected \"brakes\" or \"computed-torque\", got \"{other}\"")),
    }
}

/// A `[dynamics]` error: message and, where known, the byte range of the value in the file.
pub type SpecError = (String, Option<std::ops::Range<usize>>);

/// Validate `[dynamics]` (errors name the key and carry the value's place).
pub fn dynamics_settings(spec: &DynamicsSpec) -> Result<DynamicsSettings, SpecError> {
    let at =
        |key: &'static str, span: std::ops::Range<usize>| move |e: String| (format!("dynamics.{key}: {e}"), Some(span.clone()));
    let val = |v: &Option<Spanned<f64>>, default: f64| v.as_ref().map_or(default, |s| *s.get_ref());
    let span_of = |v: &Option<Spanned<f64>>| v.as_ref().map(|s| s.span());
    let modes = match &spec.link_modes {
        Some(m) => {
            let n = *m.get_ref();
            usize::try_from(n)
                .ok()
                .filter(|n| (1..=50).contains(n))
                .ok_or_else(|| (format!("dynamics.link_modes: expected 1 to 50 modes per link, got {n}"), Some(m.span())))?
        }
        None => 4,
    };
    let zeta = val(&spec.link_damping_ratio, 0.02);
    let links_word = spec.links.as_ref().map_or("rigid", |s| s.get_ref().as_str());
    let links = parse_links(links_word, modes, zeta).map_err(|e| {
        let span = if e.starts_with("link damping") { span_of(&spec.link_damping_ratio) } else { None };
        let span = span.or_else(|| spec.links.as_ref().map(|s| s.span()));
        let key = if e.starts_with("link damping") { "link_damping_ratio" } else { "links" };
        (format!("dynamics.{key}: {e}"), span)
    })?;
    if links == LinkModel::Rigid && (spec.link_modes.is_some() || spec.link_damping_ratio.is_some()) {
        let span = spec.link_modes.as_ref().map(|s| s.span()).or_else(|| span_of(&spec.link_damping_ratio));
        return Err(("dynamics: link_modes and link_damping_ratio need links = \"flexible\"".into(), span));
    }
    let drives_word = spec.drives.as_ref().map_or("brakes", |s| s.get_ref().as_str());
    let bw = val(&spec.bandwidth_hz, ComputedTorqueGains::default().bandwidth_hz);
    let dr = val(&spec.loop_damping_ratio, ComputedTorqueGains::default().damping_ratio);
    let drives = parse_drives(drives_word, bw, dr).map_err(|e| {
        let (key, span) = if e.starts_with("bandwidth") {
            ("bandwidth_hz", span_of(&spec.bandwidth_hz))
        } else if e.starts_with("loop damping") {
            ("loop_damping_ratio", span_of(&spec.loop_damping_ratio))
        } else {
            ("drives", spec.drives.as_ref().map(|s| s.span()))
        };
        (format!("dynamics.{key}: {e}"), span)
    })?;
    if drives == DriveModel::BrakesLocked && (spec.bandwidth_hz.is_some() || spec.loop_damping_ratio.is_some()) {
        let span = span_of(&spec.bandwidth_hz).or_else(|| span_of(&spec.loop_damping_ratio));
        return Err(("dynamics: bandwidth_hz and loop_damping_ratio need drives = \"computed-torque\"".into(), span));
    }
    let modal_cutoff_hz = match &spec.modal_cutoff_hz {
        Some(c) => {
            let v = *c.get_ref();
            if v.is_nan() || v <= 0.0 {
                return Err(at("modal_cutoff_hz", c.span())(format!(
                    "expected a positive number of Hz (inf keeps every mode), got {v}"
                )));
            }
            Some(v)
        }
        None => None,
    };
    let steps_per_tooth = match &spec.steps_per_tooth {
        Some(s) => {
            let n = *s.get_ref();
            Some(
                usize::try_from(n)
                    .ok()
                    .filter(|n| (4..=4096).contains(n))
                    .ok_or_else(|| at("steps_per_tooth", s.span())(format!("expected 4 to 4096 steps, got {n}")))?,
            )
        }
        None => None,
    };
    let rediscretize_joint_change = match &spec.rediscretize_mrad {
        Some(r) => {
            let v = *r.get_ref();
            if !(v.is_finite() && v >= 0.0) {
                return Err(at("rediscretize_mrad", r.span())(format!("expected a number >= 0 mrad, got {v}")));
            }
            Some(v * 1e-3)
        }
        None => None,
    };
    Ok(DynamicsSettings { links, drives, modal_cutoff_hz, steps_per_tooth, rediscretize_joint_change })
}

/// [`dynamics_settings`] with the error located in `text` (`file:line:col: message`).
pub fn dynamics_settings_in(spec: &DynamicsSpec, text: &str) -> Result<DynamicsSettings, (String, Option<(usize, usize)>)> {
    dynamics_settings(spec).map_err(|(msg, span)| match span {
        Some(r) => {
            let (line, col, line_text) = locate(text, r.start);
            (format!("{msg}\n    | {line_text}"), Some((line, col)))
        }
        None => (msg, None),
    })
}

/// The robot's dynamic model, rigid- or flexible-link.
#[derive(Debug, Clone)]
pub enum DynamicModel {
    /// Rigid links.
    Rigid(Box<RigidLinkAssembly>),
    /// Craig-Bampton links.
    Flexible(Box<FlexibleLinkAssembly>),
}

impl ModelAtPose for DynamicModel {
    fn model_at(&self, q: &Joints) -> LinearizedModel {
        match self {
            DynamicModel::Rigid(a) => a.model_at(q),
            DynamicModel::Flexible(a) => a.model_at(q),
        }
    }
    fn update(&self, q: &Joints, model: &mut LinearizedModel) {
        match self {
            DynamicModel::Rigid(a) => ModelAtPose::update(a.as_ref(), q, model),
            DynamicModel::Flexible(a) => ModelAtPose::update(a.as_ref(), q, model),
        }
    }
    fn cheap_update(&self) -> bool {
        match self {
            DynamicModel::Rigid(a) => a.as_ref().cheap_update(),
            DynamicModel::Flexible(a) => a.as_ref().cheap_update(),
        }
    }
    fn static_tool_compliance(&self, q: &Joints) -> Option<nalgebra::Matrix3<f64>> {
        match self {
            DynamicModel::Rigid(a) => ModelAtPose::static_tool_compliance(a.as_ref(), q),
            DynamicModel::Flexible(a) => ModelAtPose::static_tool_compliance(a.as_ref(), q),
        }
    }
    fn carry_state(&self, from: &Joints, to: &Joints, x: &mut nalgebra::DVector<f64>) {
        match self {
            DynamicModel::Rigid(a) => ModelAtPose::carry_state(a.as_ref(), from, to, x),
            DynamicModel::Flexible(a) => ModelAtPose::carry_state(a.as_ref(), from, to, x),
        }
    }
}

/// The model of `settings` for `robot` with the tool centre point `tcp` (flange frame), and lines
/// describing it (links, drives, which data are estimates). Only the GP225 preset has inertial
/// data (estimates) and link geometry (estimates).
pub fn build_dynamic_model(
    robot: &Robot,
    tcp: &Frame,
    settings: &DynamicsSettings,
) -> Result<(DynamicModel, Vec<String>), String> {
    if robot.name != Robot::gp225().name {
        return Err(format!(
            "dynamic model: inertial data are available only for the GP225 preset (estimates); robot \"{}\" has none",
            robot.name
        ));
    }
    let inertia = RobotInertia::gp225(robot);
    let drives = settings.drives;
    let mut description = vec![match drives {
        DriveModel::BrakesLocked => {
            "drives: brakes locked, motor sides held (joint-spring model, Eq. 10-11 in dynamics)".to_string()
        }
        DriveModel::ComputedTorque(g) => format!(
            "drives: computed torque, PD on motor-side positions (Eq. 12-13), {} Hz, damping ratio {}",
            g.bandwidth_hz, g.damping_ratio
        ),
        DriveModel::IndependentPd { .. } => "drives: independent joint PD on motor-side positions".to_string(),
    }];
    let model = match settings.links {
        LinkModel::Rigid => {
            description.push("links: rigid".into());
            DynamicModel::Rigid(Box::new(
                RigidLinkAssembly::new(robot, &inertia, tcp, drives).map_err(|e| format!("dynamic model: {e}"))?,
            ))
        }
        LinkModel::Flexible { modes, damping_ratio } => {
            let cb = CraigBamptonOptions { max_modes: modes, ..CraigBamptonOptions::default() };
            let links = flexible_links_from_estimates(&gp225_link_estimates(), BEAM_ELEMENTS, &cb, damping_ratio)
                .map_err(|e| format!("flexible links: {e}"))?;
            description.push(format!(
                "links: flexible, GP225 box-member ESTIMATES ({BEAM_ELEMENTS} Timoshenko beams each), Craig-Bampton with {modes} modes per link, {:.1} % modal damping",
                damping_ratio * 100.0
            ));
            DynamicModel::Flexible(Box::new(
                FlexibleLinkAssembly::new(robot, &inertia, links, tcp, drives).map_err(|e| format!("dynamic model: {e}"))?,
            ))
        }
    };
    description
        .push(format!("({}; joint stiffness/damping: published Digital-Model values, x10^3 scale, see data.md)", inertia.note));
    Ok((model, description))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn spec(text: &str) -> DynamicsSpec {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn defaults_are_the_quasi_static_assumptions() {
        let s = dynamics_settings(&DynamicsSpec::default()).unwrap();
        assert_eq!(s, DynamicsSettings::default());
        assert_eq!(s.time_modal_cutoff_hz(), None);
        assert_eq!(s.process_settings(), ProcessSettings::default());
        let f = dynamics_settings(&spec("links = \"flexible\"")).unwrap();
        assert_eq!(f.links, LinkModel::Flexible { modes: 4, damping_ratio: 0.02 });
        assert_eq!(f.time_modal_cutoff_hz(), Some(FLEXIBLE_MODAL_CUTOFF_HZ));
        assert_eq!(f.process_settings().rediscretize_joint_change, FLEXIBLE_REDISCRETIZE_RAD);
    }

    #[test]
    fn every_key_is_read() {
        let s = dynamics_settings(&spec(
            "links = \"flexible\"\nlink_modes = 6\nlink_damping_ratio = 0.03\ndrives = \"computed-torque\"\nbandwidth_hz = 25\nloop_damping_ratio = 0.8\nmodal_cutoff_hz = inf\nsteps_per_tooth = 48\nrediscretize_mrad = 0.5\n",
        ))
        .unwrap();
        assert_eq!(s.links, LinkModel::Flexible { modes: 6, damping_ratio: 0.03 });
        assert_eq!(s.drives, DriveModel::ComputedTorque(ComputedTorqueGains { bandwidth_hz: 25.0, damping_ratio: 0.8 }));
        assert_eq!(s.modal_cutoff_hz, Some(f64::INFINITY));
        assert_eq!(s.steps_per_tooth, Some(48));
        assert_eq!(s.process_settings().rediscretize_joint_change, 0.5e-3);
        assert_eq!(s.process_settings().modal_cutoff_hz, Some(f64::INFINITY));
        assert_eq!(dynamics_settings(&spec("drives = \"locked\"")).unwrap().drives, DriveModel::BrakesLocked);
    }

    #[test]
    fn bad_values_name_the_key_and_the_place() {
        let check = |text: &str, key: &str, line: usize, col: usize| {
            let (msg, pos) = dynamics_settings_in(&spec(text), text).unwrap_err();
            assert!(msg.starts_with(&format!("dynamics.{key}")) || msg.starts_with("dynamics:"), "{msg}");
            assert_eq!(pos, Some((line, col)), "{text}: {msg}");
            msg
        };
        let m = check("links = \"soft\"", "links", 1, 9);
        assert!(m.contains("expected \"rigid\" or \"flexible\", got \"soft\""), "{m}");
        let m = check("drives = \"rigid\"", "drives", 1, 10);
        assert!(m.contains("\"brakes\" or \"computed-torque\""), "{m}");
        check("drives = \"computed-torque\"\nbandwidth_hz = -3", "bandwidth_hz", 2, 16);
        check("drives = \"computed-torque\"\nloop_damping_ratio = 0", "loop_damping_ratio", 2, 22);
        check("links = \"flexible\"\nlink_modes = 0", "link_modes", 2, 14);
        check("links = \"flexible\"\nlink_damping_ratio = 1.5", "link_damping_ratio", 2, 22);
        check("modal_cutoff_hz = 0", "modal_cutoff_hz", 1, 19);
        check("modal_cutoff_hz = nan", "modal_cutoff_hz", 1, 19);
        check("steps_per_tooth = 2", "steps_per_tooth", 1, 19);
        check("rediscretize_mrad = -1", "rediscretize_mrad", 1, 21);
        let m = check("bandwidth_hz = 30", "", 1, 16);
        assert!(m.contains("need drives = \"computed-torque\""), "{m}");
        let m = check("link_modes = 3", "", 1, 14);
        assert!(m.contains("need links = \"flexible\""), "{m}");
    }

    #[test]
    fn the_builder_gives_the_chosen_coordinates() {
        let robot = Robot::gp225();
        let tcp = Frame::from(&robomach::cell::tcp_along_flange_z(0.3));
        let q = Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians());
        let (rigid, _) = build_dynamic_model(&robot, &tcp, &DynamicsSettings::default()).unwrap();
        assert_eq!(rigid.model_at(&q).n_dof(), 6);
        let ct = DynamicsSettings { drives: parse_drives("computed-torque", 20.0, 1.0).unwrap(), ..Default::default() };
        assert_eq!(build_dynamic_model(&robot, &tcp, &ct).unwrap().0.model_at(&q).n_dof(), 12);
        let flex = DynamicsSettings { links: parse_links("flexible", 2, 0.02).unwrap(), ..Default::default() };
        let (m, d) = build_dynamic_model(&robot, &tcp, &flex).unwrap();
        assert_eq!(m.model_at(&q).n_dof(), 6 + 6 * (6 + 2));
        assert!(d.iter().any(|l| l.contains("ESTIMATES")), "{d:?}");
        // Every builder method reaches the flexible assembly (the time simulation relies on them).
        assert!(!m.cheap_update() && rigid.cheap_update());
        let c = m.static_tool_compliance(&q).unwrap();
        let lin = m.model_at(&q);
        let oracle = &lin.tool_map * lin.stiffness.clone().cholesky().unwrap().solve(&lin.tool_map.transpose());
        assert!((0..9).all(|k| (c[(k / 3, k % 3)] - oracle[(k / 3, k % 3)]).abs() < 1e-8 * c.amax()));
        assert!(rigid.static_tool_compliance(&q).is_none());
        let x0 = nalgebra::DVector::from_element(lin.n_dof(), 1e-4);
        let mut x = x0.clone();
        m.carry_state(&q, &Joints::zeros(), &mut x);
        assert!((&x - &x0).amax() > 1e-9, "flexible coordinates are re-expressed");
        let mut other = robot.clone();
        other.name = "other".into();
        assert!(build_dynamic_model(&other, &tcp, &flex).unwrap_err().contains("GP225"));
    }
}
