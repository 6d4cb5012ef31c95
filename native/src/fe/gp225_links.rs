//! Parametric ESTIMATES of the Yaskawa GP225 link structures (the real geometry is not published).
//!
//! Every link is idealised as a straight prismatic box member between its two joint interfaces,
//! placed in the zero pose of the robot base frame (`docs/data.md` section 1: J2 at (0.325, 0, 0.650) m,
//! J3 at (0.325, 0, 1.800) m, wrist centre at (1.550, 0, 2.100) m, flange at (1.800, 0, 2.100) m).
//! The outer box dimensions are engineering guesses; the wall thickness is solved so that
//! `rho A L` equals the `docs/data.md` link mass estimate (link1 400 kg, link2 230, link3 250, link4 80,
//! link5 35, link6 5), i.e. the structure carries all the link's mass (motors and gears smeared into
//! the walls), which errs on the soft/heavy side. Materials: cast iron for the cast housings, steel
//! for the forearm and flange. All figures are estimates: keep them configurable and label outputs
//! that use them.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use super::mesh::{BoxBeamSpec, beam_line_mesh, box_beam_hex_mesh};
use super::{FeError, Interface, Material, Section};
use crate::craig_bampton::LinkModel;

/// One estimated link: a box member from `start` to `end` (base frame at zero pose, m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkEstimate {
    /// "link1" .. "link6".
    pub name: String,
    /// Proximal joint interface (name, position [m]).
    pub start_joint: String,
    /// Position of the proximal interface [m].
    pub start: [f64; 3],
    /// Distal joint interface name.
    pub end_joint: String,
    /// Position of the distal interface [m].
    pub end: [f64; 3],
    /// Target mass [kg] (`docs/data.md` estimate).
    pub mass: f64,
    /// Material.
    pub material: Material,
    /// Outer width [m] (local y = base y at zero pose).
    pub width: f64,
    /// Outer height [m].
    pub height: f64,
    /// Wall thickness [m] solved from the mass: `A = m / (rho L)`, `A = 2 t (b + h) - 4 t^2`.
    pub wall: f64,
    /// What the estimate stands for.
    pub note: String,
}

/// (name, proximal joint, position, distal joint, position, mass, material, width, height, note).
type Row = (&'static str, &'static str, [f64; 3], &'static str, [f64; 3], f64, Material, f64, f64, &'static str);

fn wall_for_mass(mass: f64, rho: f64, length: f64, b: f64, h: f64) -> f64 {
    let area = mass / (rho * length);
    let s = b + h;
    (s - (s * s - 4.0 * area).max(0.0).sqrt()) / 4.0
}

/// The six GP225 link estimates (see the module documentation; ESTIMATES, not datasheet values).
pub fn gp225_link_estimates() -> Vec<LinkEstimate> {
    let ci = Material::CAST_IRON;
    let st = Material::STEEL;
    let rows: [Row; 6] = [
        (
            "link1",
            "J1",
            [0.0, 0.0, 0.650],
            "J2",
            [0.325, 0.0, 0.650],
            400.0,
            ci,
            0.50,
            0.50,
            "S-axis turret: J1 axis to the J2 axis offset a1",
        ),
        ("link2", "J2", [0.325, 0.0, 0.650], "J3", [0.325, 0.0, 1.800], 230.0, ci, 0.30, 0.22, "lower arm, a2 = 1.150 m"),
        (
            "link3",
            "J3",
            [0.325, 0.0, 1.800],
            "J4",
            [0.625, 0.0, 2.100],
            250.0,
            ci,
            0.40,
            0.35,
            "elbow housing to the R-axis bearing",
        ),
        ("link4", "J4", [0.625, 0.0, 2.100], "J5", [1.550, 0.0, 2.100], 80.0, st, 0.22, 0.22, "forearm (R) to the wrist centre"),
        ("link5", "J5", [1.550, 0.0, 2.100], "J6", [1.800, 0.0, 2.100], 35.0, ci, 0.20, 0.20, "wrist B housing to the flange"),
        ("link6", "J6", [1.800, 0.0, 2.100], "flange", [1.850, 0.0, 2.100], 5.0, st, 0.16, 0.16, "T flange disc (nearly rigid)"),
    ];
    rows.iter()
        .map(|&(name, j0, start, j1, end, mass, material, width, height, note)| {
            let length = (Vector3::from(end) - Vector3::from(start)).norm();
            LinkEstimate {
                name: name.into(),
                start_joint: j0.into(),
                start,
                end_joint: j1.into(),
                end,
                mass,
                material,
                width,
                height,
                wall: wall_for_mass(mass, material.density, length, width, height),
                note: format!("ESTIMATE (geometry not published): {note}"),
            }
        })
        .collect()
}

impl LinkEstimate {
    /// Member length [m].
    pub fn length(&self) -> f64 {
        (Vector3::from(self.end) - Vector3::from(self.start)).norm()
    }

    /// Box section of the estimate.
    pub fn section(&self) -> Section {
        Section::HollowRect { b: self.width, h: self.height, t: self.wall }
    }

    /// Rotation from the local mesh frame (x along the member, y = base y) to the base frame.
    fn frame(&self) -> Matrix3<f64> {
        let ex = (Vector3::from(self.end) - Vector3::from(self.start)).normalize();
        let up = if ex.y.abs() < 0.9 { Vector3::y() } else { Vector3::z() };
        let ez = ex.cross(&up).normalize();
        let ey = ez.cross(&ex);
        Matrix3::from_columns(&[ex, ey, ez])
    }

    /// Beam-line model (Timoshenko elements), interfaces tied to the two end nodes.
    pub fn beam_link(&self, n_elements: usize) -> Result<LinkModel, FeError> {
        let r = self.frame();
        let mesh = beam_line_mesh(self.start, self.end, n_elements, self.section(), self.material, r.column(1).into())?;
        let last = mesh.nodes.len() - 1;
        Ok(LinkModel {
            name: self.name.clone(),
            interfaces: vec![
                Interface { name: self.start_joint.clone(), position: self.start, nodes: vec![0] },
                Interface { name: self.end_joint.clone(), position: self.end, nodes: vec![last] },
            ],
            mesh,
        })
    }

    /// Hexahedral box-tube model placed in the base frame, interfaces tied to the end faces by
    /// rigid spiders.
    pub fn hex_link(&self, n_length: usize, n_wall: usize, n_side: usize) -> Result<LinkModel, FeError> {
        let l = self.length();
        let spec = BoxBeamSpec {
            length: l,
            width: self.width,
            height: self.height,
            wall: Some(self.wall),
            n_length,
            n_wall,
            n_width: n_side,
            n_height: n_side,
        };
        let mut mesh = box_beam_hex_mesh(&spec, self.material)?;
        let tol = 1e-9 * l;
        let a = mesh.nodes_on_plane([0.0; 3], [1.0, 0.0, 0.0], tol);
        let b = mesh.nodes_on_plane([l, 0.0, 0.0], [1.0, 0.0, 0.0], tol);
        let r = self.frame();
        let s = Vector3::from(self.start);
        for p in mesh.nodes.iter_mut() {
            *p = (s + r * Vector3::from(*p)).into();
        }
        Ok(LinkModel {
            name: self.name.clone(),
            interfaces: vec![
                Interface { name: self.start_joint.clone(), position: self.start, nodes: a },
                Interface { name: self.end_joint.clone(), position: self.end, nodes: b },
            ],
            mesh,
        })
    }
}
