//! Cell frames (`docs/model.md` Eq. 1, 4, 5): robot base `b`, a two-axis rotary table `wb`,
//! the workpiece `wp` placed on it, and the tool (TCP) on the flange.
//!
//! - Table: `T_b_wb = T_b_table * Rx(tilt) * Rz(rotation)`; `T_b_table` puts the table's
//!   rotation centre (on the table top, z up) in the robot base.
//! - Placement: `T_wb_wp = Tx(x) Ty(y) Tz(z) * Rz(rotation)`: position on the table and rotation
//!   about the table z axis; z is the fixture height.
//! - Workpiece in base: `T_b_wp = T_b_wb * T_wb_wp` (Eq. 1).
//! - CL points come in the workpiece frame with a tool axis pointing from the tip toward the
//!   spindle. The tool frame has z from the flange toward the tip (so z = -axis); its x axis is
//!   the free rotation about the tool axis (the redundancy of section 1), set by `tool_spin`.
//!
//! Lengths in metres, angles in radians.

use crate::robot::Frame;
use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// A two-axis (tilt + rotation) rotary table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RotaryTable {
    /// Pose of the table's rotation centre in the robot base (z up along the rotation axis at
    /// zero tilt).
    pub pose: Isometry3<f64>,
    /// Tilt about the table's x axis [rad].
    pub tilt: f64,
    /// Rotation about the (tilted) table z axis [rad].
    pub rotation: f64,
}

impl RotaryTable {
    /// A level table whose centre is at `(x, y, z)` [m] in the robot base.
    pub fn level_at(x: f64, y: f64, z: f64) -> Self {
        RotaryTable { pose: Isometry3::translation(x, y, z), tilt: 0.0, rotation: 0.0 }
    }
    /// `T_b_wb`.
    pub fn frame(&self) -> Frame {
        let iso = self.pose
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), self.tilt)
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.rotation);
        Frame::from(&iso)
    }
}

/// Workpiece placement on the table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Placement {
    /// Position on the table [m].
    pub x: f64,
    /// Position on the table [m].
    pub y: f64,
    /// Fixture height above the table top [m].
    pub z: f64,
    /// Rotation about the table z axis [rad].
    pub rotation: f64,
}

impl Placement {
    /// `T_wb_wp`.
    pub fn frame(&self) -> Frame {
        let iso = Isometry3::from_parts(
            Translation3::new(self.x, self.y, self.z),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.rotation),
        );
        Frame::from(&iso)
    }
}

/// The machining cell around one robot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// The rotary table.
    pub table: RotaryTable,
    /// Where the workpiece sits on the table.
    pub placement: Placement,
    /// TCP in the flange frame (`T_6_tool`); z from the flange toward the tool tip.
    pub tcp: Isometry3<f64>,
    /// Rotation of the tool frame about the tool axis [rad], measured from the projection of
    /// the robot base x axis (base y where the tool axis is along x).
    pub tool_spin: f64,
}

impl Cell {
    /// The demo and default cell of `docs/data.md`: level table centred at (1900, 0, 650) mm in the robot
    /// base, workpiece at the table origin, a 300 mm tool along the flange z axis, no tool spin.
    pub fn default_demo() -> Self {
        Cell {
            table: RotaryTable::level_at(1.9, 0.0, 0.65),
            placement: Placement::default(),
            tcp: tcp_along_flange_z(0.3),
            tool_spin: 0.0,
        }
    }

    /// TCP frame `T_6_tool`.
    pub fn tcp_frame(&self) -> Frame {
        Frame::from(&self.tcp)
    }

    /// Workpiece in the robot base, `T_b_wp = T_b_wb * T_wb_wp` (Eq. 1).
    pub fn part_in_base(&self) -> Frame {
        self.table.frame().compose(&self.placement.frame())
    }

    /// The tool frame in the robot base for a CL point given in the workpiece frame: origin at
    /// the tip, z = -(tool axis), x = `tool_x` (part frame) where the program fixes it, else from
    /// `tool_spin`. `part` is [`Cell::part_in_base`] (passed in so per-point loops compute it once).
    pub fn tool_frame_at(
        &self,
        part: &Frame,
        position: &Vector3<f64>,
        tool_axis: &Vector3<f64>,
        tool_x: Option<&Vector3<f64>>,
    ) -> Frame {
        let z = -(part.r * tool_axis);
        let fixed = tool_x.map(|x| part.r * x).map(|x| x - z * z.dot(&x)).filter(|x| x.norm() > 1e-9);
        let x = match fixed {
            Some(x) => x.normalize(),
            None => {
                let reference = if z.x.abs() < 0.99 { Vector3::x() } else { Vector3::y() };
                let e1 = (reference - z * z.dot(&reference)).normalize();
                let e2 = z.cross(&e1);
                let (s, c) = self.tool_spin.sin_cos();
                e1 * c + e2 * s
            }
        };
        let y = z.cross(&x);
        Frame { r: Matrix3::from_columns(&[x, y, z]), p: part.transform_point(position) }
    }
}

/// A TCP `length` [m] along the flange z axis (straight spindle on the flange normal).
pub fn tcp_along_flange_z(length: f64) -> Isometry3<f64> {
    Isometry3::translation(0.0, 0.0, length)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_compose_as_eq1() {
        let cell = Cell {
            table: RotaryTable { pose: Isometry3::translation(2.0, 0.1, 0.5), tilt: 0.3, rotation: 0.7 },
            placement: Placement { x: 0.1, y: -0.05, z: 0.02, rotation: 0.4 },
            tcp: tcp_along_flange_z(0.3),
            tool_spin: 0.0,
        };
        // Independent composition with nalgebra isometries.
        let expected = cell.table.pose
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.3)
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.7)
            * Translation3::new(0.1, -0.05, 0.02)
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.4);
        let f = cell.part_in_base();
        assert!((f.p - expected.translation.vector).norm() < 1e-14);
        assert!((f.r - expected.rotation.to_rotation_matrix().into_inner()).norm() < 1e-14);
    }

    #[test]
    fn tool_frame_points_down_for_a_vertical_axis() {
        let mut cell = Cell {
            table: RotaryTable::level_at(2.0, 0.0, 0.5),
            placement: Placement::default(),
            tcp: tcp_along_flange_z(0.3),
            tool_spin: 0.0,
        };
        let part = cell.part_in_base();
        let t = cell.tool_frame_at(&part, &Vector3::new(0.01, 0.02, 0.03), &Vector3::z(), None);
        assert!((t.r.column(2) - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-15);
        assert!((t.r.column(0) - Vector3::x()).norm() < 1e-15);
        assert!((t.p - Vector3::new(2.01, 0.02, 0.53)).norm() < 1e-15);
        assert!((t.r.determinant() - 1.0).abs() < 1e-14);
        cell.tool_spin = std::f64::consts::FRAC_PI_2;
        let t = cell.tool_frame_at(&part, &Vector3::zeros(), &Vector3::z(), None);
        // spin about z_tool = -z_base by +90 deg turns x_base into -y_base
        assert!((t.r.column(0) + Vector3::y()).norm() < 1e-15);
        // A program-fixed x axis wins over the spin (and is orthogonalized to the axis).
        let t = cell.tool_frame_at(&part, &Vector3::zeros(), &Vector3::z(), Some(&Vector3::new(0.0, 1.0, 0.2)));
        assert!((t.r.column(0) - Vector3::y()).norm() < 1e-15);
    }
}
