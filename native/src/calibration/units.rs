//! Units at the edges of the calibration API: user data in mm / deg / N mm, stiffness reported in
//! N m/rad, N mm/rad, N m/deg or N mm/deg, Cartesian stiffness in N/m or N/mm. Everything in the
//! other calibration modules is SI (m, rad, N, N m).
//!
//! API: [`LengthUnit`], [`AngleUnit`], [`Units`], [`StiffnessUnit`], [`CartesianStiffnessUnit`],
//! [`LoadTestRecord`] (a load test in user units) -> [`LoadTest`].

use super::compliance_identification::LoadTest;
use crate::robot::{Frame, Joints};
use nalgebra::{Matrix3, Vector3, Vector6};

/// A unit of length.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LengthUnit {
    /// Metre (SI).
    Metre,
    /// Millimetre.
    Millimetre,
}

impl LengthUnit {
    /// Metres per unit.
    pub fn to_si(self) -> f64 {
        match self {
            LengthUnit::Metre => 1.0,
            LengthUnit::Millimetre => 1e-3,
        }
    }
}

/// A unit of angle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AngleUnit {
    /// Radian (SI).
    Radian,
    /// Degree.
    Degree,
}

impl AngleUnit {
    /// Radians per unit.
    pub fn to_si(self) -> f64 {
        match self {
            AngleUnit::Radian => 1.0,
            AngleUnit::Degree => std::f64::consts::PI / 180.0,
        }
    }
}

/// The length and angle units of a data set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Units {
    /// Unit of positions and translations (and of the lever arm in moments: N x length).
    pub length: LengthUnit,
    /// Unit of joint values and rotations.
    pub angle: AngleUnit,
}

impl Units {
    /// SI: m, rad, N m.
    pub const SI: Units = Units { length: LengthUnit::Metre, angle: AngleUnit::Radian };
    /// The shop-floor units of robomach's files: mm, deg, N mm.
    pub const MM_DEG: Units = Units { length: LengthUnit::Millimetre, angle: AngleUnit::Degree };
}

/// A unit of joint (torsional) stiffness.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StiffnessUnit {
    /// N m/rad (SI).
    NmPerRad,
    /// N mm/rad.
    NmmPerRad,
    /// N m/deg.
    NmPerDeg,
    /// N mm/deg.
    NmmPerDeg,
}

impl StiffnessUnit {
    /// N m/rad per unit.
    pub fn to_si(self) -> f64 {
        let deg = AngleUnit::Degree.to_si();
        match self {
            StiffnessUnit::NmPerRad => 1.0,
            StiffnessUnit::NmmPerRad => 1e-3,
            StiffnessUnit::NmPerDeg => 1.0 / deg,
            StiffnessUnit::NmmPerDeg => 1e-3 / deg,
        }
    }
    /// Unit symbol.
    pub fn symbol(self) -> &'static str {
        match self {
            StiffnessUnit::NmPerRad => "N m/rad",
            StiffnessUnit::NmmPerRad => "N mm/rad",
            StiffnessUnit::NmPerDeg => "N m/deg",
            StiffnessUnit::NmmPerDeg => "N mm/deg",
        }
    }
    /// A stiffness in this unit from one in N m/rad.
    pub fn from_si_value(self, k: f64) -> f64 {
        k / self.to_si()
    }
}

/// A unit of Cartesian (translational) stiffness.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CartesianStiffnessUnit {
    /// N/m (SI).
    NPerM,
    /// N/mm.
    NPerMm,
}

impl CartesianStiffnessUnit {
    /// N/m per unit.
    pub fn to_si(self) -> f64 {
        match self {
            CartesianStiffnessUnit::NPerM => 1.0,
            CartesianStiffnessUnit::NPerMm => 1e3,
        }
    }
}

/// A load test as a data file holds it, in the file's [`Units`]: what a reader fills before
/// [`LoadTestRecord::to_load_test`].
#[derive(Debug, Clone, PartialEq)]
pub struct LoadTestRecord {
    /// Joint values [angle unit].
    pub q: [f64; 6],
    /// TCP position in the flange frame [length unit].
    pub tcp_position: [f64; 3],
    /// TCP orientation in the flange frame (rotation matrix, no unit).
    pub tcp_rotation: Matrix3<f64>,
    /// Force at the TCP in the base frame [N].
    pub force: [f64; 3],
    /// Moment at the TCP in the base frame [N x length unit].
    pub moment: [f64; 3],
    /// Measured translation [length unit].
    pub translation: [f64; 3],
    /// Measured rotation (small rotation vector) [angle unit].
    pub rotation: [f64; 3],
    /// Standard deviation of the translation [length unit].
    pub sigma_translation: f64,
    /// Standard deviation of the rotation [angle unit].
    pub sigma_rotation: f64,
    /// Which of dx, dy, dz, rx, ry, rz were measured.
    pub measured: [bool; 6],
    /// Pose group label.
    pub group: String,
}

impl LoadTestRecord {
    /// Convert to the SI [`LoadTest`].
    pub fn to_load_test(&self, units: Units) -> LoadTest {
        let l = units.length.to_si();
        let a = units.angle.to_si();
        let t = &self.translation;
        let r = &self.rotation;
        LoadTest {
            q: Joints::from_fn(|i, _| self.q[i] * a),
            tcp: Frame { r: self.tcp_rotation, p: Vector3::from(self.tcp_position) * l },
            wrench: Vector6::new(
                self.force[0],
                self.force[1],
                self.force[2],
                self.moment[0] * l,
                self.moment[1] * l,
                self.moment[2] * l,
            ),
            displacement: Vector6::new(t[0] * l, t[1] * l, t[2] * l, r[0] * a, r[1] * a, r[2] * a),
            sigma: Vector6::new(
                self.sigma_translation * l,
                self.sigma_translation * l,
                self.sigma_translation * l,
                self.sigma_rotation * a,
                self.sigma_rotation * a,
                self.sigma_rotation * a,
            ),
            measured: self.measured,
            group: self.group.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibration::TestRng;
    use crate::calibration::compliance_identification::tests::{gp225, synthetic_tests, true_compliance};
    use crate::calibration::compliance_identification::{IdentificationOptions, identify_from_load_tests};

    #[test]
    fn calibration_units_round_trip_through_the_public_types() {
        // The same tests written in mm / deg / N mm and read back give the same fit as the SI ones.
        let (chain, c0) = gp225();
        let c_true = true_compliance(&c0);
        let mut rng = TestRng::new(11);
        let si = synthetic_tests(&chain, &c_true, 25, 5e-6, true, &mut rng);
        let (l, a) = (1e3, 180.0 / std::f64::consts::PI); // m -> mm, rad -> deg
        let records: Vec<LoadTestRecord> = si
            .iter()
            .map(|t| LoadTestRecord {
                q: std::array::from_fn(|i| t.q[i] * a),
                tcp_position: std::array::from_fn(|i| t.tcp.p[i] * l),
                tcp_rotation: t.tcp.r,
                force: std::array::from_fn(|i| t.wrench[i]),
                moment: std::array::from_fn(|i| t.wrench[3 + i] * l),
                translation: std::array::from_fn(|i| t.displacement[i] * l),
                rotation: std::array::from_fn(|i| t.displacement[3 + i] * a),
                sigma_translation: t.sigma[0] * l,
                sigma_rotation: t.sigma[3] * a,
                measured: t.measured,
                group: t.group.clone(),
            })
            .collect();
        let back: Vec<LoadTest> = records.iter().map(|r| r.to_load_test(Units::MM_DEG)).collect();
        let options = IdentificationOptions::from_stiffness(&c0.map(|c| 1.0 / c));
        let f1 = identify_from_load_tests(&chain, &si, &options).unwrap_or_else(|e| panic!("{e}"));
        let f2 = identify_from_load_tests(&chain, &back, &options).unwrap_or_else(|e| panic!("{e}"));
        for i in 0..6 {
            assert!((f1.compliance[i] / f2.compliance[i] - 1.0).abs() < 1e-9);
            assert!((f1.std[i] / f2.std[i] - 1.0).abs() < 1e-6);
        }
        // SI records are the identity
        let same = records[0].to_load_test(Units::MM_DEG);
        assert!((same.q - si[0].q).norm() < 1e-12 && (same.wrench - si[0].wrench).norm() < 1e-9);
        // stiffness units: 1 N m/rad = 1000 N mm/rad = pi/180 N m/deg
        let k = f1.stiffness[1];
        assert!((StiffnessUnit::NmmPerRad.from_si_value(k) / k - 1e3).abs() < 1e-9);
        assert!((StiffnessUnit::NmPerDeg.from_si_value(k) / k - std::f64::consts::PI / 180.0).abs() < 1e-15);
        for u in [StiffnessUnit::NmPerRad, StiffnessUnit::NmmPerRad, StiffnessUnit::NmPerDeg, StiffnessUnit::NmmPerDeg] {
            assert!((u.from_si_value(k) * u.to_si() / k - 1.0).abs() < 1e-14, "{}", u.symbol());
        }
        // 156.4 N/mm (data.md oracle) = 1.564e5 N/m
        assert!((156.4 * CartesianStiffnessUnit::NPerMm.to_si() - 1.564e5 * CartesianStiffnessUnit::NPerM.to_si()).abs() < 1e-9);
    }
}
