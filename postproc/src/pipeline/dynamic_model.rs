//! The robot's dynamic model from the job's validated `[dynamics]`
//! ([`DynamicsSettings`](crate::inputs::dynamics::DynamicsSettings)): rigid links, or the GP225
//! link estimates as Craig-Bampton superelements, or the user's own links (meshes reduced here,
//! superelements as saved), with brakes or computed-torque drives (Eq. 12-13).
//! [`build_dynamic_model`] is the one place that turns these settings into a model:
//! `simulate --dynamic`, `modes` and `frf` all call it. The user's link files are read before, by
//! [`load_user_links`](crate::inputs::job_inputs::load_user_links).

use crate::inputs::dynamics::{DynamicsSettings, LinkModel, UserLinkSource};
use crate::inputs::job_inputs::UserLinkData;
use crate::pipeline::link_reduction::{flexible_link, reduce_link_model};
use robomach::craig_bampton::CraigBamptonOptions;
use robomach::fe::gp225_links::gp225_link_estimates;
use robomach::linearized_model::LinearizedModel;
use robomach::multibody_assembly::LinkBody;
use robomach::multibody_assembly::{DriveModel, FlexibleLinkAssembly, RigidLinkAssembly, flexible_links_from_estimates};
use robomach::process_dynamics::ModelAtPose;
use robomach::rigid_body_dynamics::RobotInertia;
use robomach::robot::{Frame, Joints, Robot};

/// Beam elements per flexible link of the GP225 estimates.
pub const BEAM_ELEMENTS: usize = 8;

/// How far [m] a mesh interface's group centroid may lie off its joint axis and still be moved
/// onto it (a CAD mesh of a bore or flange is never exactly symmetric about the axis).
pub const AXIS_SNAP_TOLERANCE: f64 = 2e-3;

/// Where an interface without a given position goes: onto the joint axis (zero pose). If the
/// neighbouring link on that joint is flexible its interface point is taken (the two must
/// meet), else the centroid's projection on the axis. `Err(off-axis distance [m])` when the
/// centroid is more than [`AXIS_SNAP_TOLERANCE`] off the axis.
fn interface_on_axis(
    centroid: [f64; 3],
    axis_point: &nalgebra::Vector3<f64>,
    axis: &nalgebra::Vector3<f64>,
    neighbour: Option<[f64; 3]>,
) -> Result<[f64; 3], f64> {
    let c = nalgebra::Vector3::from(centroid);
    let along = axis.dot(&(c - axis_point));
    let off = (c - axis_point - axis * along).norm();
    if off > AXIS_SNAP_TOLERANCE {
        return Err(off);
    }
    Ok(neighbour.unwrap_or_else(|| (axis_point + axis * along).into()))
}

/// User link number `k` of `settings` as a flexible link (a mesh is reduced here, from `data`,
/// the link as read by [`load_user_links`](crate::inputs::job_inputs::load_user_links)); errors
/// name the file. Mesh interfaces without a given position are put on their joint axes
/// ([`interface_on_axis`]).
fn user_flexible_link(
    robot: &Robot,
    settings: &DynamicsSettings,
    k: usize,
    data: &UserLinkData,
) -> Result<(robomach::multibody_assembly::FlexibleLink, String), String> {
    let u = &settings.user_links[k];
    let (se, what) = match (&u.source, data) {
        (UserLinkSource::Mesh { path, settings: ms }, UserLinkData::Mesh(read)) => {
            let mut link = (**read).clone();
            let zero = robomach::kinematics::Chain::new(robot).frames(&Joints::zeros());
            let estimates = gp225_link_estimates();
            // The flexible link on the other side of `joint` (1-based), if it is an estimate.
            let flexible_neighbour = |joint: usize, proximal: bool| -> Option<[f64; 3]> {
                let other = if proximal { joint.checked_sub(1).filter(|&j| j >= 1)? } else { joint };
                if other > 6 || settings.user_links.iter().any(|o| o.joint == other) {
                    return None;
                }
                match settings.links {
                    LinkModel::Flexible { .. } => estimates.get(other - 1).map(|e| if proximal { e.end } else { e.start }),
                    LinkModel::Rigid => None,
                }
            };
            let mut moved = Vec::new();
            for side in 0..2 {
                let joint = u.joint + side; // proximal on joint `u.joint`, distal on the next
                if ms.interfaces[side].position.is_some() || joint > 6 {
                    continue;
                }
                let (p, a) = (zero.joint[joint - 1].p, zero.axis[joint - 1]);
                let iface = &mut link.interfaces[side];
                let target = interface_on_axis(iface.position, &p, &a, flexible_neighbour(joint, side == 0)).map_err(|off| {
                    format!(
                        "{}: interface '{}' (centroid of its group) is {:.3} mm off the joint {joint} axis at the zero pose (limit {:.1} mm): is the mesh in the robot base frame at the zero pose, in the given units? Else give dynamics.link positions",
                        path.display(),
                        iface.name,
                        off * 1e3,
                        AXIS_SNAP_TOLERANCE * 1e3
                    )
                })?;
                let shift = (nalgebra::Vector3::from(target) - nalgebra::Vector3::from(iface.position)).norm();
                moved.push(format!("interface {} moved {:.3} mm onto the joint {joint} axis", iface.name, shift * 1e3));
                iface.position = target;
            }
            let se = reduce_link_model(path, &link, ms)?;
            let mut what = format!("mesh {} ({} modes at most", path.display(), ms.max_modes);
            for m in moved {
                what.push_str("; ");
                what.push_str(&m);
            }
            what.push(')');
            (se, what)
        }
        (UserLinkSource::Superelement(path), UserLinkData::Superelement(se)) => {
            ((**se).clone(), format!("superelement {}", path.display()))
        }
        _ => return Err(format!("dynamic model: user link {} was read as another kind of file", u.joint)),
    };
    let modes = se
        .modal_frequencies_hz
        .first()
        .map_or_else(|| "no modes".to_string(), |f| format!("{} modes from {f:.1} Hz", se.n_modes()));
    let estimate = RobotInertia::gp225(robot).links.get(u.joint - 1).map_or(f64::NAN, |b| b.mass);
    let line = format!(
        "link {}: the user's {what}, {:.1} kg (replaces the estimate's {estimate:.1} kg, which includes motors and gears), {modes}, {:.1} % modal damping",
        u.joint,
        se.mass,
        u.damping_ratio * 100.0
    );
    Ok((flexible_link(se, u.damping_ratio)?, line))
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
/// describing it (links, drives, which data are estimates). `user_links` are the files of
/// `settings.user_links` as read (one each, in order). Only the GP225 preset has inertial data
/// (estimates) and link geometry (estimates).
pub fn build_dynamic_model(
    robot: &Robot,
    tcp: &Frame,
    settings: &DynamicsSettings,
    user_links: &[UserLinkData],
) -> Result<(DynamicModel, Vec<String>), String> {
    if user_links.len() != settings.user_links.len() {
        return Err(format!(
            "dynamic model: {} user link files read for {} [[dynamics.link]] entries",
            user_links.len(),
            settings.user_links.len()
        ));
    }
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
        _ if !settings.user_links.is_empty() => {
            let mut links: [LinkBody; 6] = match settings.links {
                LinkModel::Rigid => std::array::from_fn(|_| LinkBody::Rigid),
                LinkModel::Flexible { modes, damping_ratio } => {
                    let cb = CraigBamptonOptions { max_modes: modes, ..CraigBamptonOptions::default() };
                    flexible_links_from_estimates(&gp225_link_estimates(), BEAM_ELEMENTS, &cb, damping_ratio)
                        .map_err(|e| format!("flexible links: {e}"))?
                }
            };
            description.push(match settings.links {
                LinkModel::Rigid => "other links: rigid".to_string(),
                LinkModel::Flexible { modes, .. } => {
                    format!("other links: flexible, GP225 box-member ESTIMATES, Craig-Bampton with {modes} modes per link")
                }
            });
            for (k, u) in settings.user_links.iter().enumerate() {
                let (link, line) = user_flexible_link(robot, settings, k, &user_links[k])?;
                links[u.joint - 1] = LinkBody::Flexible(Box::new(link));
                description.push(line);
            }
            DynamicModel::Flexible(Box::new(FlexibleLinkAssembly::new(robot, &inertia, links, tcp, drives).map_err(|e| {
                format!(
                    "dynamic model: {e} (a [[dynamics.link]] superelement or given positions must put its interfaces on the joint axes at the zero pose, meeting a flexible neighbour's)"
                )
            })?))
        }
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
    description.push(format!(
        "({}; joint stiffness/damping: published Digital-Model values, x10^3 scale, see docs/data.md)",
        inertia.note
    ));
    Ok((model, description))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::inputs::dynamics::{DynamicsSpec, dynamics_settings, parse_drives, parse_links};
    use crate::inputs::job_inputs::load_user_links;
    use crate::inputs::link_meshes::read_link_mesh;
    use crate::pipeline::link_reduction::reduce_link_model;
    use robomach::multibody_assembly::flexible_links_from_estimates;
    use std::path::{Path, PathBuf};

    fn spec(text: &str) -> DynamicsSpec {
        toml::from_str(text).unwrap()
    }

    /// [`build_dynamic_model`] with the user links' files read.
    fn build(robot: &Robot, tcp: &Frame, settings: &DynamicsSettings) -> Result<(DynamicModel, Vec<String>), String> {
        build_dynamic_model(robot, tcp, settings, &load_user_links(settings).map_err(|e| e.to_string())?)
    }

    #[test]
    fn the_builder_gives_the_chosen_coordinates() {
        let robot = Robot::gp225();
        let tcp = Frame::from(&robomach::cell::tcp_along_flange_z(0.3));
        let q = Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians());
        let (rigid, _) = build(&robot, &tcp, &DynamicsSettings::default()).unwrap();
        assert_eq!(rigid.model_at(&q).n_dof(), 6);
        let ct = DynamicsSettings { drives: parse_drives("computed-torque", 20.0, 1.0).unwrap(), ..Default::default() };
        assert_eq!(build(&robot, &tcp, &ct).unwrap().0.model_at(&q).n_dof(), 12);
        let flex = DynamicsSettings { links: parse_links("flexible", 2, 0.02).unwrap(), ..Default::default() };
        let (m, d) = build(&robot, &tcp, &flex).unwrap();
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
        assert!(build(&other, &tcp, &flex).unwrap_err().contains("GP225"));
    }

    /// Link 4 of the GP225 estimates (a steel box tube along base x at the zero pose) meshed with
    /// hexahedra, written as MSH in mm and named in `[[dynamics.link]]`.
    fn forearm_mesh(dir: &Path, z_offset: f64) -> PathBuf {
        let e = &gp225_link_estimates()[3];
        let spec = robomach::fe::mesh::BoxBeamSpec {
            length: e.length(),
            width: e.width,
            height: e.height,
            wall: Some(e.wall),
            n_length: 24,
            n_wall: 1,
            n_width: 4,
            n_height: 4,
        };
        let mut link = robomach::craig_bampton::LinkModel::box_tube("forearm", &spec, e.material).unwrap();
        for p in &mut link.mesh.nodes {
            for k in 0..3 {
                p[k] += e.start[k];
            }
            p[2] += z_offset;
        }
        let groups: Vec<(&str, &[usize])> = link.interfaces.iter().map(|i| (i.name.as_str(), i.nodes.as_slice())).collect();
        let path = dir.join("forearm.msh");
        std::fs::write(&path, robomach::fe::gmsh::write_msh41(&link.mesh, &groups, 1e3).unwrap()).unwrap();
        path
    }

    /// A user's meshed forearm in the assembly: the mesh and its saved superelement give the same
    /// model; against the estimates' Timoshenko-beam forearm (same tube) the arm modes agree within
    /// 1 % and the forearm's first bending mode within 5 % (solid hexahedra vs beam theory).
    #[test]
    fn a_user_meshed_link_replaces_the_estimate() {
        let dir = std::env::temp_dir().join(format!("robomach-userlink-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        forearm_mesh(&dir, 0.0);
        let robot = Robot::gp225();
        let tcp = Frame::from(&robomach::cell::tcp_along_flange_z(0.3));
        let q = Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians());
        let text = "[[link]]\njoint = 4\nmesh = \"forearm.msh\"\nmaterial = \"steel\"\nmodes = 3\n";
        let settings = dynamics_settings(&spec(text), &dir).unwrap();
        assert_eq!(settings.user_links.len(), 1);
        assert!(settings.has_flexible_links());
        let (mesh_model, lines) = build(&robot, &tcp, &settings).unwrap();
        assert!(lines.iter().any(|l| l.contains("link 4: the user's mesh")), "{lines:?}");
        let lin = mesh_model.model_at(&q);
        assert_eq!(lin.n_dof(), 6 + 6 + 3);
        // The same link as a saved superelement.
        let se = match &settings.user_links[0].source {
            UserLinkSource::Mesh { path, settings } => {
                reduce_link_model(path, &read_link_mesh(path, settings).unwrap(), settings).unwrap()
            }
            other => panic!("{other:?}"),
        };
        std::fs::write(dir.join("forearm.json"), se.to_json().unwrap()).unwrap();
        let s2 = dynamics_settings(&spec("[[link]]\njoint = 4\nsuperelement = \"forearm.json\"\n"), &dir).unwrap();
        let lin2 = build(&robot, &tcp, &s2).unwrap().0.model_at(&q);
        // (The mesh route moved the face centroids onto the joint axes: a round-off shift here.)
        assert!((&lin.mass - &lin2.mass).amax() < 1e-9 * lin.mass.amax());
        assert!((&lin.stiffness - &lin2.stiffness).amax() < 1e-9 * lin.stiffness.amax());
        // Against the beam estimate of the same tube (only link 4 flexible there too).
        let est = gp225_link_estimates();
        let cb = CraigBamptonOptions { max_modes: 3, ..CraigBamptonOptions::default() };
        let beams = flexible_links_from_estimates(&est, BEAM_ELEMENTS, &cb, 0.02).unwrap();
        let mut links: [LinkBody; 6] = std::array::from_fn(|_| LinkBody::Rigid);
        links[3] = beams[3].clone();
        let inertia = RobotInertia::gp225(&robot);
        let beam_asm = FlexibleLinkAssembly::new(&robot, &inertia, links, &tcp, DriveModel::BrakesLocked).unwrap();
        let fa = robomach::modal_analysis::modal_analysis(&lin).unwrap().frequencies_hz;
        let fb = robomach::modal_analysis::modal_analysis(&beam_asm.model_at(&q)).unwrap().frequencies_hz;
        for k in 0..6 {
            assert!((fa[k] / fb[k] - 1.0).abs() < 0.01, "arm mode {k}: solid {} vs beam {} Hz", fa[k], fb[k]);
        }
        assert!((fa[6] / fb[6] - 1.0).abs() < 0.05, "first forearm mode: solid {} vs beam {} Hz", fa[6], fb[6]);
        eprintln!("solid forearm: {:.2?} Hz; beam forearm: {:.2?} Hz", &fa[..8], &fb[..8]);
        std::fs::remove_dir_all(&dir).ok();
    }

    /// A CAD mesh is never exactly on the axes: within 2 mm the interfaces are moved onto them
    /// (and said so), beyond that the error names the file, the interface and the distance.
    #[test]
    fn user_mesh_interfaces_are_moved_onto_the_joint_axes() {
        let dir = std::env::temp_dir().join(format!("robomach-userlink-axis-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let robot = Robot::gp225();
        let tcp = Frame::from(&robomach::cell::tcp_along_flange_z(0.3));
        let text = "[[link]]\njoint = 4\nmesh = \"forearm.msh\"\nmodes = 2\n";
        forearm_mesh(&dir, 0.5e-3);
        let settings = dynamics_settings(&spec(text), &dir).unwrap();
        let (_, lines) = build(&robot, &tcp, &settings).unwrap();
        let line = lines.iter().find(|l| l.contains("link 4")).unwrap();
        assert!(line.contains("interface A moved 0.500 mm onto the joint 4 axis"), "{line}");
        assert!(line.contains("interface B moved 0.500 mm onto the joint 5 axis"), "{line}");
        // Next to the flexible estimates the interfaces go to the neighbours' points.
        let flex = dynamics_settings(&spec(&format!("links = \"flexible\"\nlink_modes = 2\n{text}")), &dir).unwrap();
        let (m, _) = build(&robot, &tcp, &flex).unwrap();
        assert_eq!(m.model_at(&Joints::zeros()).n_dof(), 6 + 6 * (6 + 2));
        forearm_mesh(&dir, 5e-3);
        let e = build(&robot, &tcp, &settings).unwrap_err();
        assert!(e.contains("forearm.msh") && e.contains("5.000 mm off the joint 4 axis"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
