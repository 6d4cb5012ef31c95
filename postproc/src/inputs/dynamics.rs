//! `[dynamics]` of a job file: which links (rigid, the GP225 link estimates as Craig-Bampton
//! superelements, or the user's own meshes and superelements), which drives (brakes, or computed
//! torque with PD on the motor-side positions, Eq. 12-13) and how the time simulation runs (modal
//! cut-off, steps per tooth period). [`dynamics_settings`] validates the table into
//! [`DynamicsSettings`]; the model itself is built by
//! [`build_dynamic_model`](crate::pipeline::dynamic_model::build_dynamic_model).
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
//!
//! [[dynamics.link]]           # your own link: replaces the link moved by `joint` (flexible)
//! joint = 4
//! mesh = "forearm.msh"        # Gmsh MSH 4.1 in the robot base frame at the zero pose ...
//! units = "mm"                # ... in mm (default) or m
//! material = "steel"          # steel, cast-iron, aluminium or "E_GPa,poisson,density_kg_m3"
//! interfaces = ["A", "B"]     # physical groups at the proximal and distal joint axes
//! modes = 6                   # fixed-interface modes (default 4, or link_modes with links = "flexible")
//! damping_ratio = 0.02        # their modal damping (default 0.02, or link_damping_ratio)
//! # interface nodes: the group centroids moved onto the joint axes (at most 2 mm off), or
//! # positions = [[x, y, z], [x, y, z]] in mesh units
//! # or: superelement = "forearm.superelement.json" (from `robomach reduce-link`)
//! ```
//!

use crate::diagnostics::locate;
use crate::inputs::link_meshes::{LinkMeshSettings, mesh_unit_scale, structural_material};
use robomach::craig_bampton::MeshInterface;
use robomach::multibody_assembly::{ComputedTorqueGains, DriveModel};
use robomach::process_dynamics::ProcessSettings;
use serde::Deserialize;
use std::path::{Path, PathBuf};
use toml::Spanned;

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
    /// `[[dynamics.link]]`: the user's own links.
    pub link: Option<Vec<UserLinkSpec>>,
}

/// `[[dynamics.link]]` as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UserLinkSpec {
    /// The joint that moves the link (1..6).
    pub joint: Spanned<i64>,
    /// Gmsh MSH 4.1 mesh file (relative to the job file).
    pub mesh: Option<Spanned<String>>,
    /// Saved superelement (JSON from `robomach reduce-link`), instead of a mesh.
    pub superelement: Option<Spanned<String>>,
    /// Mesh length unit, "mm" (default) or "m".
    pub units: Option<Spanned<String>>,
    /// Structural material (default "steel").
    pub material: Option<Spanned<String>>,
    /// Physical groups of the proximal and distal interfaces (default ["A", "B"]).
    pub interfaces: Option<Spanned<Vec<String>>>,
    /// Interface node positions in mesh units (default: the groups' centroids).
    pub positions: Option<Spanned<Vec<[f64; 3]>>>,
    /// Fixed-interface modes (default link_modes, else 4).
    pub modes: Option<Spanned<i64>>,
    /// Keep modes up to this frequency [Hz] (default: no limit).
    pub f_max_hz: Option<Spanned<f64>>,
    /// Modal damping ratio (default link_damping_ratio, else 0.02).
    pub damping_ratio: Option<Spanned<f64>>,
}

/// Where a user link comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum UserLinkSource {
    /// A mesh to reduce.
    Mesh {
        /// The mesh file.
        path: PathBuf,
        /// Material, units, interfaces and modes.
        settings: LinkMeshSettings,
    },
    /// A saved superelement.
    Superelement(PathBuf),
}

/// A validated `[[dynamics.link]]`.
#[derive(Debug, Clone, PartialEq)]
pub struct UserLink {
    /// The joint that moves the link (1..6).
    pub joint: usize,
    /// Mesh or superelement.
    pub source: UserLinkSource,
    /// Modal damping ratio of its modes (Eq. 8).
    pub damping_ratio: f64,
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
#[derive(Debug, Clone, PartialEq)]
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
    /// The user's own links (`[[dynamics.link]]`), each flexible.
    pub user_links: Vec<UserLink>,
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
            user_links: Vec::new(),
        }
    }
}

impl DynamicsSettings {
    /// The modal cut-off the time simulation uses: the given one; else 1 kHz with flexible links
    /// and the full model with rigid ones.
    pub fn time_modal_cutoff_hz(&self) -> Option<f64> {
        match (self.modal_cutoff_hz, self.has_flexible_links()) {
            (Some(c), _) => Some(c),
            (None, true) => Some(FLEXIBLE_MODAL_CUTOFF_HZ),
            (None, false) => None,
        }
    }

    /// Whether any link is flexible (the estimates, or a user link).
    pub fn has_flexible_links(&self) -> bool {
        matches!(self.links, LinkModel::Flexible { .. }) || !self.user_links.is_empty()
    }

    /// The time simulation's settings: modal cut-off and re-discretization threshold (given, or
    /// the defaults for the links), the rest [`ProcessSettings::default`].
    pub fn process_settings(&self) -> ProcessSettings {
        let d = ProcessSettings::default();
        let thr = match (self.rediscretize_joint_change, self.has_flexible_links()) {
            (Some(t), _) => t,
            (None, true) => FLEXIBLE_REDISCRETIZE_RAD,
            (None, false) => d.rediscretize_joint_change,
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

/// Validate `[dynamics]` (errors name the key and carry the value's place); relative link files
/// are resolved against `base_dir` (the job file's folder).
pub fn dynamics_settings(spec: &DynamicsSpec, base_dir: &Path) -> Result<DynamicsSettings, SpecError> {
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
    let mut user_links: Vec<UserLink> = Vec::new();
    for (k, l) in spec.link.iter().flatten().enumerate() {
        let u = user_link(l, k, base_dir, modes, zeta)?;
        if let Some(j) = user_links.iter().position(|o| o.joint == u.joint) {
            return Err((
                format!("dynamics.link[{k}].joint: joint {} already has a link (dynamics.link[{j}])", u.joint),
                Some(l.joint.span()),
            ));
        }
        user_links.push(u);
    }
    Ok(DynamicsSettings { links, drives, modal_cutoff_hz, steps_per_tooth, rediscretize_joint_change, user_links })
}

/// One `[[dynamics.link]]` (number `k`, 0-based); `modes`, `zeta`: the `[dynamics]` defaults.
fn user_link(l: &UserLinkSpec, k: usize, base_dir: &Path, modes: usize, zeta: f64) -> Result<UserLink, SpecError> {
    let key = |name: &str| format!("dynamics.link[{k}].{name}");
    let joint = usize::try_from(*l.joint.get_ref())
        .ok()
        .filter(|j| (1..=6).contains(j))
        .ok_or_else(|| (format!("{}: expected a joint 1 to 6, got {}", key("joint"), l.joint.get_ref()), Some(l.joint.span())))?;
    let damping_ratio = match &l.damping_ratio {
        Some(d) if d.get_ref().is_finite() && (0.0..1.0).contains(d.get_ref()) => *d.get_ref(),
        Some(d) => {
            return Err((format!("{}: expected 0 <= zeta < 1, got {}", key("damping_ratio"), d.get_ref()), Some(d.span())));
        }
        None => zeta,
    };
    let mesh_only = [
        ("units", l.units.as_ref().map(|v| v.span())),
        ("material", l.material.as_ref().map(|v| v.span())),
        ("interfaces", l.interfaces.as_ref().map(|v| v.span())),
        ("positions", l.positions.as_ref().map(|v| v.span())),
        ("modes", l.modes.as_ref().map(|v| v.span())),
        ("f_max_hz", l.f_max_hz.as_ref().map(|v| v.span())),
    ];
    let source = match (&l.mesh, &l.superelement) {
        (Some(_), Some(se)) => {
            return Err((format!("{}: give mesh or superelement, not both", key("superelement")), Some(se.span())));
        }
        (None, Some(se)) => {
            if let Some((name, span)) = mesh_only.iter().find(|(_, s)| s.is_some()) {
                return Err((format!("{}: only for a mesh (a superelement is already reduced)", key(name)), span.clone()));
            }
            UserLinkSource::Superelement(base_dir.join(se.get_ref()))
        }
        (Some(mesh), None) => {
            let path = base_dir.join(mesh.get_ref());
            let scale = match &l.units {
                Some(u) => mesh_unit_scale(u.get_ref()).map_err(|e| (format!("{}: {e}", key("units")), Some(u.span())))?,
                None => 1e-3,
            };
            let material = match &l.material {
                Some(m) => structural_material(m.get_ref()).map_err(|e| (format!("{}: {e}", key("material")), Some(m.span())))?,
                None => robomach::fe::Material::STEEL,
            };
            let groups = match &l.interfaces {
                Some(g) => match &g.get_ref()[..] {
                    [a, b] => [a.clone(), b.clone()],
                    other => {
                        return Err((
                            format!(
                                "{}: expected the two physical groups [proximal, distal], got {}",
                                key("interfaces"),
                                other.len()
                            ),
                            Some(g.span()),
                        ));
                    }
                },
                None => ["A".to_string(), "B".to_string()],
            };
            let positions: [Option<[f64; 3]>; 2] = match &l.positions {
                Some(p) => match &p.get_ref()[..] {
                    [a, b] if a.iter().chain(b).all(|v| v.is_finite()) => [Some(*a), Some(*b)],
                    _ => {
                        return Err((
                            format!("{}: expected two finite points [[x, y, z], [x, y, z]]", key("positions")),
                            Some(p.span()),
                        ));
                    }
                },
                None => [None, None],
            };
            let max_modes = match &l.modes {
                Some(m) => usize::try_from(*m.get_ref())
                    .ok()
                    .filter(|n| (1..=200).contains(n))
                    .ok_or_else(|| (format!("{}: expected 1 to 200 modes, got {}", key("modes"), m.get_ref()), Some(m.span())))?,
                None => modes,
            };
            let f_max_hz = match &l.f_max_hz {
                Some(f) if *f.get_ref() > 0.0 => *f.get_ref(),
                Some(f) => {
                    return Err((
                        format!("{}: expected a positive frequency, got {}", key("f_max_hz"), f.get_ref()),
                        Some(f.span()),
                    ));
                }
                None => f64::INFINITY,
            };
            let [g0, g1] = groups;
            let name = Path::new(mesh.get_ref())
                .file_stem()
                .map_or_else(|| format!("link{joint}"), |s| s.to_string_lossy().into_owned());
            UserLinkSource::Mesh {
                path,
                settings: LinkMeshSettings {
                    name,
                    material,
                    scale,
                    interfaces: [
                        MeshInterface { group: g0, position: positions[0] },
                        MeshInterface { group: g1, position: positions[1] },
                    ],
                    max_modes,
                    f_max_hz,
                },
            }
        }
        (None, None) => {
            return Err((
                format!("dynamics.link[{k}]: give mesh = \"FILE.msh\" or superelement = \"FILE.json\""),
                Some(l.joint.span()),
            ));
        }
    };
    Ok(UserLink { joint, source, damping_ratio })
}

/// [`dynamics_settings`] with the error located in `text` (`file:line:col: message`).
pub fn dynamics_settings_in(
    spec: &DynamicsSpec,
    text: &str,
    base_dir: &Path,
) -> Result<DynamicsSettings, (String, Option<(usize, usize)>)> {
    dynamics_settings(spec, base_dir).map_err(|(msg, span)| match span {
        Some(r) => {
            let (line, col, line_text) = locate(text, r.start);
            (format!("{msg}\n    | {line_text}"), Some((line, col)))
        }
        None => (msg, None),
    })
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
        let s = dynamics_settings(&DynamicsSpec::default(), Path::new("/jobs")).unwrap();
        assert_eq!(s, DynamicsSettings::default());
        assert_eq!(s.time_modal_cutoff_hz(), None);
        assert_eq!(s.process_settings(), ProcessSettings::default());
        let f = dynamics_settings(&spec("links = \"flexible\""), Path::new("/jobs")).unwrap();
        assert_eq!(f.links, LinkModel::Flexible { modes: 4, damping_ratio: 0.02 });
        assert_eq!(f.time_modal_cutoff_hz(), Some(FLEXIBLE_MODAL_CUTOFF_HZ));
        assert_eq!(f.process_settings().rediscretize_joint_change, FLEXIBLE_REDISCRETIZE_RAD);
    }

    #[test]
    fn every_key_is_read() {
        let s = dynamics_settings(&spec(
            "links = \"flexible\"\nlink_modes = 6\nlink_damping_ratio = 0.03\ndrives = \"computed-torque\"\nbandwidth_hz = 25\nloop_damping_ratio = 0.8\nmodal_cutoff_hz = inf\nsteps_per_tooth = 48\nrediscretize_mrad = 0.5\n",
        ), Path::new("/jobs"))
        .unwrap();
        assert_eq!(s.links, LinkModel::Flexible { modes: 6, damping_ratio: 0.03 });
        assert_eq!(s.drives, DriveModel::ComputedTorque(ComputedTorqueGains { bandwidth_hz: 25.0, damping_ratio: 0.8 }));
        assert_eq!(s.modal_cutoff_hz, Some(f64::INFINITY));
        assert_eq!(s.steps_per_tooth, Some(48));
        assert_eq!(s.process_settings().rediscretize_joint_change, 0.5e-3);
        assert_eq!(s.process_settings().modal_cutoff_hz, Some(f64::INFINITY));
        assert_eq!(dynamics_settings(&spec("drives = \"locked\""), Path::new("/jobs")).unwrap().drives, DriveModel::BrakesLocked);
    }

    #[test]
    fn bad_values_name_the_key_and_the_place() {
        let check = |text: &str, key: &str, line: usize, col: usize| {
            let (msg, pos) = dynamics_settings_in(&spec(text), text, Path::new("/jobs")).unwrap_err();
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
    fn user_link_errors_name_the_key_and_the_place() {
        let base = Path::new("/jobs");
        let check = |text: &str, key: &str, line: usize| {
            let (msg, pos) = dynamics_settings_in(&spec(text), text, base).unwrap_err();
            assert!(msg.contains(key), "{msg}");
            assert_eq!(pos.map(|p| p.0), Some(line), "{text}: {msg}");
        };
        check("[[link]]\njoint = 7\nmesh = \"a.msh\"", "dynamics.link[0].joint: expected a joint 1 to 6", 2);
        check("[[link]]\njoint = 2\nmesh = \"a.msh\"\nsuperelement = \"a.json\"", "not both", 4);
        check("[[link]]\njoint = 2\nsuperelement = \"a.json\"\nmaterial = \"steel\"", "link[0].material: only for a mesh", 4);
        check("[[link]]\njoint = 2", "give mesh", 2);
        check("[[link]]\njoint = 2\nmesh = \"a.msh\"\nunits = \"inch\"", "link[0].units", 4);
        check("[[link]]\njoint = 2\nmesh = \"a.msh\"\ninterfaces = [\"A\"]", "link[0].interfaces", 4);
        check("[[link]]\njoint = 2\nmesh = \"a.msh\"\nmaterial = \"cheese\"", "link[0].material", 4);
        check("[[link]]\njoint = 2\nmesh = \"a.msh\"\n[[link]]\njoint = 2\nmesh = \"b.msh\"", "already has a link", 5);
        check("[[link]]\njoint = 2\nmesh = \"a.msh\"\ndamping_ratio = 2", "link[0].damping_ratio", 4);
        // A missing file is an error when the job's files are read that names it.
        let s = dynamics_settings(&spec("[[link]]\njoint = 2\nmesh = \"nowhere.msh\""), base).unwrap();
        let e = crate::inputs::job_inputs::load_user_links(&s).unwrap_err().to_string();
        assert!(e.contains("/jobs/nowhere.msh"), "{e}");
    }
}
