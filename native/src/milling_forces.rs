//! Milling forces: the Altintas linear edge-force mechanistic model with axial (helix) slices
//! (`docs/model.md` section 5, Eq. 14; Altintas, *Manufacturing Automation*, 2nd ed., chapter 2).
//!
//! For tooth `j` at spindle angle `phi` and height `z` above the tool tip, the immersion angle is
//! `phi_j(z) = phi + pitch_j - (2 tan(beta) / D) z` (helix lag). Inside the engagement window
//! `[phi_st, phi_ex]` (angles wrapped into `[0, 2 pi)`) the chip thickness is `h = f_z sin(phi_j)`
//! and an axial slice `dz` carries (Eq. 14)
//!
//! ```text
//! dF_t = K_te dz + K_tc h dz,   dF_r = K_re dz + K_rc h dz,   dF_a = K_ae dz + K_ac h dz
//! dF_x = -dF_t cos(phi_j) - dF_r sin(phi_j)
//! dF_y =  dF_t sin(phi_j) - dF_r cos(phi_j)
//! dF_z =  dF_a
//! ```
//!
//! outside it nothing (edge terms included). The edge terms use `dz`, not the edge length
//! `dS = dz / cos(beta)`: the edge coefficients are per unit axial depth, as identified from
//! average forces with the closed forms of [`mean_force_closed_form`].
//!
//! Cutting frame: `x` = feed direction, `z` = tool axis from the tip toward the spindle,
//! `y = z x x`. The tool turns clockwise seen from the spindle (M03): the tooth at immersion
//! `phi` sits at `R (sin phi, cos phi)`, so `phi = 0` is the `+y` side and `phi = pi/2` points
//! along the feed. Up (conventional) milling cuts `phi` in `[0, phi_ex]` and leaves the wall on
//! `+y`; down (climb) milling cuts `[phi_st, pi]` and leaves the wall on `-y`.
//!
//! Forces are affine in the feed per tooth: `F = F_edge + f_z F_per_feed`. [`ForceHistory`]
//! keeps the two parts apart so that feed scheduling (Eq. 17) rescales without recomputing.
//!
//! **Sampling.** Each sample of a [`ForceHistory`] is the *exact average* of the force over its
//! sample interval `[phi_k, phi_k + dphi)` (closed-form integral of the piecewise-trigonometric
//! integrand over the interval intersected with the engagement window), not a point value.
//! The cells tile the period, so the mean of the samples equals the exact period average to
//! rounding (the closed forms to ~1e-15 relative), whatever the number of samples, and sampling
//! at the cell starts does not bias the mean at the window discontinuities. Point values at an
//! exact angle come from [`instantaneous_force`].
//!
//! SI units inside: m, N, rad, s; the material table of `docs/data.md` (N/mm^2, N/mm) is converted at
//! construction.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// Work-material cutting coefficients of the linear edge-force model (`docs/data.md` section 3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// Identifier, e.g. "al7075-t6".
    pub id: String,
    /// Tangential cutting coefficient K_tc [N/m^2].
    pub k_tc: f64,
    /// Radial cutting coefficient K_rc [N/m^2].
    pub k_rc: f64,
    /// Axial cutting coefficient K_ac [N/m^2].
    pub k_ac: f64,
    /// Tangential edge coefficient K_te [N/m].
    pub k_te: f64,
    /// Radial edge coefficient K_re [N/m].
    pub k_re: f64,
    /// Axial edge coefficient K_ae [N/m].
    pub k_ae: f64,
    /// Where the numbers come from (says "placeholder" where they are not measured data).
    pub origin: String,
}

/// `docs/data.md` section 3: id, K_tc K_rc K_ac [N/mm^2], K_te K_re K_ae [N/mm], origin.
const MATERIAL_TABLE: [(&str, [f64; 3], [f64; 3], &str); 4] = [
    (
        "al7075-t6",
        [796.0, 168.8, 222.0],
        [27.7, 26.6, 0.7],
        "Altintas/Budak textbook example (Kt 796, Kr 0.212); axial and edge terms from a 2021 CJME review, Table 5",
    ),
    ("al6082-t6", [631.0, 99.0, 273.0], [13.0, 10.0, 2.8], "CJME review Table 5 (carbide, dry); also a proxy for 6061-T6"),
    ("aisi1045", [2000.0, 800.0, 450.0], [35.0, 50.0, 2.0], "placeholder from typical literature ranges"),
    ("ti6al4v", [1900.0, 650.0, 550.0], [30.0, 45.0, 2.0], "placeholder from typical literature ranges"),
];

/// The preset identifiers, in the order of `docs/data.md` section 3.
const MATERIAL_IDS: [&str; 4] = ["al7075-t6", "al6082-t6", "aisi1045", "ti6al4v"];

impl Material {
    /// A preset of `docs/data.md` section 3 by id (case-insensitive), converted to SI:
    /// cutting coefficients N/mm^2 -> N/m^2 (x1e6), edge coefficients N/mm -> N/m (x1e3).
    pub fn preset(id: &str) -> Option<Material> {
        let id = id.trim().to_ascii_lowercase();
        MATERIAL_TABLE.iter().find(|row| row.0 == id).map(|&(id, c, e, origin)| Material {
            id: id.to_string(),
            k_tc: c[0] * 1e6,
            k_rc: c[1] * 1e6,
            k_ac: c[2] * 1e6,
            k_te: e[0] * 1e3,
            k_re: e[1] * 1e3,
            k_ae: e[2] * 1e3,
            origin: origin.to_string(),
        })
    }

    /// Identifiers accepted by [`Material::preset`].
    pub fn preset_ids() -> &'static [&'static str] {
        &MATERIAL_IDS
    }

    /// Check that all coefficients are finite and the tangential cutting coefficient is positive.
    pub fn validate(&self) -> Result<(), String> {
        let cutting = [("K_tc", self.k_tc), ("K_rc", self.k_rc), ("K_ac", self.k_ac)];
        let edge = [("K_te", self.k_te), ("K_re", self.k_re), ("K_ae", self.k_ae)];
        for (name, v) in cutting {
            if !v.is_finite() {
                return Err(format!("material '{}': cutting coefficient {name} must be finite, got {v} N/m^2", self.id));
            }
        }
        for (name, v) in edge {
            if !v.is_finite() {
                return Err(format!("material '{}': edge coefficient {name} must be finite, got {v} N/m", self.id));
            }
        }
        if self.k_tc <= 0.0 {
            return Err(format!("material '{}': K_tc must be > 0 N/m^2, got {} N/m^2", self.id, self.k_tc));
        }
        Ok(())
    }
}

/// A milling tool: cylindrical end mill with a constant helix.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tool {
    /// Diameter D [m].
    pub diameter: f64,
    /// Number of teeth N.
    pub teeth: usize,
    /// Helix angle beta [rad] (equivalent helix for inclined inserts); positive = right-hand.
    pub helix: f64,
    /// Angular position of each tooth at the tip [rad], `len == teeth`; uniform pitch is
    /// `2 pi j / N`.
    pub pitch: Vec<f64>,
    /// Name, e.g. "R390-016A16-11L".
    pub name: String,
}

impl Tool {
    /// A tool with uniform pitch `pitch_j = 2 pi j / N`. Diameter [m], helix [rad].
    pub fn uniform(name: &str, diameter: f64, teeth: usize, helix: f64) -> Tool {
        let pitch = (0..teeth).map(|j| TAU * j as f64 / teeth as f64).collect();
        Tool { diameter, teeth, helix, pitch, name: name.to_string() }
    }

    /// Sandvik CoroMill 390 R390-016A16-11L with two R390-11 T3 04E-NL inserts (`docs/data.md`
    /// section 4): D = 16 mm, 2 teeth, straight inclined edge modelled as a 10 deg equivalent helix.
    pub fn r390_016() -> Tool {
        Tool::uniform("Sandvik CoroMill 390 R390-016A16-11L", 0.016, 2, 10f64.to_radians())
    }

    /// Case-study end mill (`docs/data.md` sections 4 and 5): D = 10 mm, 2 teeth (not published,
    /// default), helix 30 deg (default).
    pub fn end_mill_10mm() -> Tool {
        Tool::uniform("end mill D10 (case study)", 0.010, 2, 30f64.to_radians())
    }

    /// Check the geometry: D > 0, N >= 1, |beta| < 90 deg, one finite pitch angle per tooth.
    pub fn validate(&self) -> Result<(), String> {
        let n = &self.name;
        if !(self.diameter.is_finite() && self.diameter > 0.0) {
            return Err(format!("tool '{n}': diameter D must be a finite value > 0 m, got {} m", self.diameter));
        }
        if self.teeth == 0 {
            return Err(format!("tool '{n}': number of teeth N must be >= 1, got 0"));
        }
        if !(self.helix.is_finite() && self.helix.abs() < 0.5 * PI) {
            return Err(format!(
                "tool '{n}': helix angle must be finite with |beta| < 90 deg, got {} rad ({} deg)",
                self.helix,
                self.helix.to_degrees()
            ));
        }
        if self.pitch.len() != self.teeth {
            return Err(format!(
                "tool '{n}': {} pitch angles given for {} teeth (one angle [rad] per tooth expected)",
                self.pitch.len(),
                self.teeth
            ));
        }
        if let Some((j, p)) = self.pitch.iter().enumerate().find(|(_, p)| !p.is_finite()) {
            return Err(format!("tool '{n}': pitch angle of tooth {j} must be finite, got {p} rad"));
        }
        Ok(())
    }

    /// Whether the teeth are equally spaced, `pitch_j = pitch_0 + 2 pi j / N` (mod 2 pi, to
    /// 1e-9 rad); then the force is periodic over the tooth period `2 pi / N`.
    pub fn is_uniform_pitch(&self) -> bool {
        let n = self.teeth as f64;
        match self.pitch.first() {
            None => true,
            Some(&p0) => self.pitch.iter().enumerate().all(|(j, &p)| {
                let d = (p - p0 - TAU * j as f64 / n).rem_euclid(TAU);
                d.min(TAU - d) < 1e-9
            }),
        }
    }

    /// Helix lag rate `2 tan(beta) / D` [rad/m]: tooth immersion lags by this times `z`.
    pub fn lag_rate(&self) -> f64 {
        2.0 * self.helix.tan() / self.diameter
    }
}

/// Milling direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum MillingMode {
    /// Up (conventional) milling: the chip starts thin at the generated wall (`phi = 0`).
    Up,
    /// Down (climb) milling: the chip ends thin at the generated wall (`phi = pi`).
    Down,
}

impl MillingMode {
    /// Parse "up"/"conventional" or "down"/"climb" (case-insensitive).
    pub fn from_name(s: &str) -> Option<MillingMode> {
        match s.trim().to_ascii_lowercase().as_str() {
            "up" | "conventional" => Some(MillingMode::Up),
            "down" | "climb" => Some(MillingMode::Down),
            _ => None,
        }
    }
    /// Lower-case name: "up" or "down".
    pub fn as_str(self) -> &'static str {
        match self {
            MillingMode::Up => "up",
            MillingMode::Down => "down",
        }
    }
}

/// Tool-workpiece engagement of an operation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Engagement {
    /// Axial depth of cut a_p [m].
    pub axial_depth: f64,
    /// Radial depth of cut (width of cut) a_e [m]; `a_e = D` is slotting.
    pub radial_depth: f64,
    /// Up or down milling.
    pub mode: MillingMode,
}

/// Engagement window `(phi_st, phi_ex)` [rad] from the radial depth (`docs/model.md` section 5):
/// up milling `(0, acos(1 - 2 a_e/D))`, down milling `(pi - acos(1 - 2 a_e/D), pi)`.
/// `a_e >= D` gives slotting `(0, pi)` in both modes; `a_e <= 0` an empty window.
pub fn engagement_window(diameter: f64, radial_depth: f64, mode: MillingMode) -> (f64, f64) {
    let ratio = (1.0 - 2.0 * radial_depth / diameter).clamp(-1.0, 1.0);
    let sweep = if radial_depth >= diameter { PI } else { ratio.acos() };
    match mode {
        MillingMode::Up => (0.0, sweep),
        MillingMode::Down => (PI - sweep, PI),
    }
}

/// Everything the force model needs for one operation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CuttingConditions {
    /// The tool.
    pub tool: Tool,
    /// The work material.
    pub material: Material,
    /// Depths of cut and milling mode.
    pub engagement: Engagement,
    /// Feed per tooth f_z [m].
    pub feed_per_tooth: f64,
}

impl CuttingConditions {
    /// Check tool, material and `a_p > 0`, `0 < a_e <= D`, `f_z > 0`, all finite.
    pub fn validate(&self) -> Result<(), String> {
        self.tool.validate()?;
        self.material.validate()?;
        let e = &self.engagement;
        if !(e.axial_depth.is_finite() && e.axial_depth > 0.0) {
            return Err(format!("axial depth of cut a_p must be a finite value > 0 m, got {} m", e.axial_depth));
        }
        if !(e.radial_depth.is_finite() && e.radial_depth > 0.0) {
            return Err(format!("radial depth of cut a_e must be a finite value > 0 m, got {} m", e.radial_depth));
        }
        let d = self.tool.diameter;
        if e.radial_depth > d * (1.0 + 1e-9) {
            return Err(format!(
                "radial depth of cut a_e = {} m ({} mm) exceeds the tool diameter D = {} m ({} mm); use a_e = D for slotting",
                e.radial_depth,
                e.radial_depth * 1e3,
                d,
                d * 1e3
            ));
        }
        if !(self.feed_per_tooth.is_finite() && self.feed_per_tooth > 0.0) {
            return Err(format!("feed per tooth f_z must be a finite value > 0 m, got {} m", self.feed_per_tooth));
        }
        Ok(())
    }

    /// Engagement window `(phi_st, phi_ex)` [rad] of these conditions ([`engagement_window`]).
    pub fn window(&self) -> (f64, f64) {
        engagement_window(self.tool.diameter, self.engagement.radial_depth, self.engagement.mode)
    }
}

/// Where and when the edge generates the machined wall at one height, and the force on the tool
/// at that instant: the surface location error is the wall-normal displacement of the edge under
/// this instantaneous force (`docs/model.md` section 7; Altintas, *Manufacturing Automation*,
/// 2nd ed., section 2.3: the chip thickness `h = f_z sin(phi_j)` of every engaged slice at the
/// event angle, Eq. 14 per slice).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SurfaceGeneration {
    /// Height above the tool tip [m] (an axial slice centre).
    pub z: f64,
    /// Sample index in the period at which a tooth edge at this height passes the
    /// wall-generating immersion (`phi = 0` up milling, `phi = pi` down milling and slotting):
    /// the sample whose interval `[phi_k, phi_k + dphi)` contains the event.
    pub sample: usize,
    /// +1 if the generated wall lies on the +y side of the tool, -1 if on -y.
    pub wall_normal_y: f64,
    /// Tooth that generates the wall at this event (0 for uniform pitch, where every tooth
    /// passes at the same angle within the tooth period).
    pub tooth: usize,
    /// Exact spindle angle of the event within the period, in `[0, period_angle)` [rad].
    pub angle: f64,
    /// Edge part of the force on the tool at `angle` [N] (cutting frame), summed over teeth and
    /// slices; the generating slice counts as engaged (it is on the wall, inside the window).
    pub edge_force: Vector3<f64>,
    /// Cutting part of that force per unit feed per tooth [N/m]: `F = edge_force + f_z per_feed_force`.
    pub per_feed_force: Vector3<f64>,
}

impl SurfaceGeneration {
    /// Force on the tool at the event [N] (cutting frame) at feed per tooth `feed_per_tooth` [m].
    #[inline]
    pub fn force_at_feed(&self, feed_per_tooth: f64) -> Vector3<f64> {
        self.edge_force + self.per_feed_force * feed_per_tooth
    }
}

/// Forces on the tool over one period in the cutting frame, `F(k) = edge[k] + f_z per_feed[k]`.
/// Sample `k` is the exact average of the force over spindle angles
/// `[k dphi, (k + 1) dphi)`, `dphi = period_angle / len()` (see the module doc).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ForceHistory {
    /// Spindle rotation covered [rad]: `2 pi / N` for uniform pitch, `2 pi` otherwise.
    pub period_angle: f64,
    /// Edge-force part at each sample [N].
    pub edge: Vec<Vector3<f64>>,
    /// Cutting part per unit feed per tooth at each sample [N/m].
    pub per_feed: Vec<Vector3<f64>>,
    /// Feed per tooth the history was built for [m].
    pub feed_per_tooth: f64,
    /// Wall generation events, by slice (and by tooth for non-uniform pitch).
    pub surface_generation: Vec<SurfaceGeneration>,
    /// Height of each axial slice centre above the tool tip [m].
    pub slice_heights: Vec<f64>,
    /// Largest chip thickness per unit feed per tooth, `h_max / f_z = max sin(phi)` over the
    /// engagement window [-] (radial chip thinning: `sqrt(1 - (1 - 2 a_e/D)^2)` for `a_e < D/2`).
    #[serde(default = "unit_ratio")]
    pub chip_thickness_ratio: f64,
    /// Mean spindle torque, edge part [N m] and cutting part per unit f_z [N m/m]:
    /// `T = T_edge + f_z T_cut` ([`mean_spindle_torque_parts`]).
    #[serde(default)]
    pub mean_torque: [f64; 2],
}

fn unit_ratio() -> f64 {
    1.0
}

/// Largest `sin(phi)` over the engagement window `[st, ex]` (within `[0, pi]`): the largest chip
/// thickness `h = f_z sin(phi)` per unit feed per tooth (Altintas, *Manufacturing Automation*,
/// 2nd ed., Eq. 2.9).
pub fn chip_thickness_ratio(st: f64, ex: f64) -> f64 {
    if st <= FRAC_PI_2 && ex >= FRAC_PI_2 { 1.0 } else { st.sin().max(ex.sin()) }
}

/// Mean spindle torque of `c` (edge part [N m], cutting part per unit f_z [N m/m]): per
/// revolution each of the `N` teeth sweeps the window once, so with the tangential slice force
/// `dF_t = (K_tc f_z sin(phi) + K_te) dz` (Eq. 2.9-2.10 of Altintas, *Manufacturing Automation*,
/// 2nd ed.) `T = N R a_p / (2 pi) [K_tc f_z (cos st - cos ex) + K_te (ex - st)]`, whatever the
/// helix and pitch. The spindle power is `T 2 pi n / 60` (n in rev/min); its cutting part is
/// `K_tc a_p a_e v_f` (specific cutting energy times removal rate).
pub fn mean_spindle_torque_parts(c: &CuttingConditions) -> [f64; 2] {
    let (st, ex) = c.window();
    let k = c.tool.teeth as f64 * 0.5 * c.tool.diameter * c.engagement.axial_depth / TAU;
    [k * c.material.k_te * (ex - st), k * c.material.k_tc * (st.cos() - ex.cos())]
}

impl ForceHistory {
    /// Mean spindle power [W] at feed per tooth `feed_per_tooth` [m] and `spindle_rpm` [rev/min].
    #[inline]
    pub fn mean_power(&self, feed_per_tooth: f64, spindle_rpm: f64) -> f64 {
        (self.mean_torque[0] + feed_per_tooth * self.mean_torque[1]) * TAU * spindle_rpm / 60.0
    }

    /// Force at sample `k` [N] at the history's feed per tooth.
    #[inline]
    pub fn force(&self, k: usize) -> Vector3<f64> {
        self.force_at_feed(k, self.feed_per_tooth)
    }

    /// Force at sample `k` [N] for another feed per tooth [m] (forces are affine in f_z).
    #[inline]
    pub fn force_at_feed(&self, k: usize, feed_per_tooth: f64) -> Vector3<f64> {
        self.edge[k] + self.per_feed[k] * feed_per_tooth
    }

    /// Period-average force [N] (exact period average: the samples are cell averages).
    pub fn mean(&self) -> Vector3<f64> {
        self.mean_at_feed(self.feed_per_tooth)
    }

    /// Period-average force [N] for another feed per tooth [m].
    pub fn mean_at_feed(&self, feed_per_tooth: f64) -> Vector3<f64> {
        if self.edge.is_empty() {
            return Vector3::zeros();
        }
        let (e, p) =
            self.edge.iter().zip(&self.per_feed).fold((Vector3::zeros(), Vector3::zeros()), |(e, p), (de, dp)| (e + de, p + dp));
        let n = self.edge.len() as f64;
        (e + p * feed_per_tooth) / n
    }

    /// Per axis, the signed sample of largest magnitude [N] (the quasi-static peak of
    /// `docs/model.md` section 4; an upper bound, see there).
    pub fn peak(&self) -> Vector3<f64> {
        let mut peak = Vector3::<f64>::zeros();
        for k in 0..self.len() {
            let f = self.force(k);
            for a in 0..3 {
                if f[a].abs() > peak[a].abs() {
                    peak[a] = f[a];
                }
            }
        }
        peak
    }

    /// Number of samples.
    #[inline]
    pub fn len(&self) -> usize {
        self.edge.len()
    }

    /// Whether the history has no samples.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.edge.is_empty()
    }

    /// Sample interval `dphi = period_angle / len()` [rad].
    #[inline]
    pub fn sample_step(&self) -> f64 {
        self.period_angle / self.len().max(1) as f64
    }

    /// Spindle angle at the start of sample `k`'s interval [rad].
    #[inline]
    pub fn sample_angle(&self, k: usize) -> f64 {
        k as f64 * self.sample_step()
    }
}

/// Spindle revolution period [s] at `rpm` [rev/min].
pub fn spindle_period(rpm: f64) -> f64 {
    60.0 / rpm
}

/// Tooth passing frequency [Hz] at `rpm` [rev/min] with `teeth` teeth.
pub fn tooth_passing_frequency(rpm: f64, teeth: usize) -> f64 {
    rpm / 60.0 * teeth as f64
}

/// Feed per tooth f_z [m] from the feed rate [m/s], spindle speed [rev/min] and teeth.
pub fn feed_per_tooth(feed: f64, rpm: f64, teeth: usize) -> f64 {
    feed / tooth_passing_frequency(rpm, teeth)
}

/// Wrap an angle into `[0, 2 pi)` (rem_euclid can round up to 2 pi for tiny negative inputs).
#[inline]
fn wrap_tau(a: f64) -> f64 {
    let r = a.rem_euclid(TAU);
    if r >= TAU { 0.0 } else { r }
}

/// Force densities per unit axial length at immersion `theta` [rad] inside the window
/// (Eq. 14 projected on x, y, z): (edge part [N/m], cutting part per unit f_z [N/m^2]).
#[inline]
fn density(m: &Material, theta: f64) -> (Vector3<f64>, Vector3<f64>) {
    let (s, c) = theta.sin_cos();
    let edge = Vector3::new(-m.k_te * c - m.k_re * s, m.k_te * s - m.k_re * c, m.k_ae);
    // h = f_z sin(theta): dF_t = K_tc sin(theta) per unit f_z, etc.
    let cut = Vector3::new(-(m.k_tc * c + m.k_rc * s) * s, (m.k_tc * s - m.k_rc * c) * s, m.k_ac * s);
    (edge, cut)
}

/// Exact integral over immersion `[p, q]` (fully engaged, `p <= q`) of the densities of
/// [`density`]: (edge [N], cutting per unit f_z [N/m]) per unit axial length.
/// Uses difference-of-trigonometric product forms so short intervals keep full relative precision:
/// `sin q - sin p = 2 cos(s/2) sin(d/2)`, `cos q - cos p = -2 sin(s/2) sin(d/2)`,
/// `sin^2 q - sin^2 p = sin(s) sin(d)`, `int sin^2 = d/2 - cos(s) sin(d)/2`, with `s = p + q`, `d = q - p`.
#[inline]
fn window_integral(m: &Material, p: f64, q: f64) -> (Vector3<f64>, Vector3<f64>) {
    let d = q - p;
    let s = q + p;
    let (sh, ch) = (0.5 * s).sin_cos();
    let sd2 = (0.5 * d).sin();
    let d_sin = 2.0 * ch * sd2; // int cos
    let d_cos = -2.0 * sh * sd2; // cos q - cos p = -int sin
    let sd = d.sin();
    let (ss, cs) = s.sin_cos();
    let int_sc = 0.5 * ss * sd; // int sin cos = (sin^2 q - sin^2 p)/2
    let int_ss = 0.5 * d - 0.5 * cs * sd; // int sin^2
    let int_s = -d_cos;
    let edge = Vector3::new(-m.k_te * d_sin - m.k_re * int_s, m.k_te * int_s - m.k_re * d_sin, m.k_ae * d);
    let cut = Vector3::new(-m.k_tc * int_sc - m.k_rc * int_ss, m.k_tc * int_ss - m.k_rc * int_sc, m.k_ac * int_s);
    (edge, cut)
}

/// Exact integral over immersion `[u, v]` (any position, `0 <= v - u <= 2 pi`) of the densities
/// intersected with the periodic engagement window `[phi_st + 2 pi m, phi_ex + 2 pi m]`.
#[inline]
fn cell_integral(m: &Material, window: (f64, f64), u: f64, v: f64) -> (Vector3<f64>, Vector3<f64>) {
    let (st, ex) = window;
    let mut edge = Vector3::zeros();
    let mut cut = Vector3::zeros();
    let m_lo = ((u - ex) / TAU).floor() as i64;
    let m_hi = ((v - st) / TAU).floor() as i64;
    for n in m_lo..=m_hi {
        let shift = TAU * n as f64;
        // Work in window-local angles so the trigonometric arguments stay in [0, pi].
        let p = (u - shift).max(st);
        let q = (v - shift).min(ex);
        if q > p {
            let (e, c) = window_integral(m, p, q);
            edge += e;
            cut += c;
        }
    }
    (edge, cut)
}

/// Axial slice centres `z_i = (i + 1/2) a_p / slices` [m] (midpoint rule) and slice height [m].
fn slice_layout(axial_depth: f64, slices: usize) -> (f64, impl Iterator<Item = f64>) {
    let dz = axial_depth / slices as f64;
    (dz, (0..slices).map(move |i| (i as f64 + 0.5) * dz))
}

/// Instantaneous force on the tool [N] at spindle angle `phi` [rad] (cutting frame): the sum of
/// Eq. 14 over the teeth and `slices` midpoint axial slices, at the conditions' feed per tooth.
pub fn instantaneous_force(c: &CuttingConditions, phi: f64, slices: usize) -> Vector3<f64> {
    let (edge, cut) = instantaneous_force_parts(c, phi, slices);
    edge + cut * c.feed_per_tooth
}

/// [`instantaneous_force`] split into (edge part [N], cutting part per unit f_z [N/m]).
pub fn instantaneous_force_parts(c: &CuttingConditions, phi: f64, slices: usize) -> (Vector3<f64>, Vector3<f64>) {
    force_parts_at(c, phi, slices, None)
}

/// Wall-generating immersion `phi_wall` [rad] and the side of the wall (+1 = +y, -1 = -y): up
/// milling generates the wall at `phi = 0` (+y), down milling and slotting at `phi = pi` (-y).
fn wall_generation(c: &CuttingConditions) -> (f64, f64) {
    match c.engagement.mode {
        MillingMode::Up if c.engagement.radial_depth < c.tool.diameter => (0.0, 1.0),
        _ => (PI, -1.0),
    }
}

/// Instantaneous force parts at spindle angle `phi`; with `on_wall = Some(i)`, the tooth of slice
/// `i` that is within rounding of the wall-generating immersion is placed exactly on it (and so
/// inside the closed window) instead of wherever rounding puts it.
fn force_parts_at(c: &CuttingConditions, phi: f64, slices: usize, on_wall: Option<usize>) -> (Vector3<f64>, Vector3<f64>) {
    let slices = slices.max(1);
    let (st, ex) = c.window();
    let (phi_wall, _) = wall_generation(c);
    let kappa = c.tool.lag_rate();
    let (dz, heights) = slice_layout(c.engagement.axial_depth, slices);
    let mut edge = Vector3::zeros();
    let mut cut = Vector3::zeros();
    for (i, z) in heights.enumerate() {
        for &pj in &c.tool.pitch {
            let mut theta = wrap_tau(phi + pj - kappa * z);
            if on_wall == Some(i) {
                let gap = (theta - phi_wall).rem_euclid(TAU);
                if gap.min(TAU - gap) < 1e-9 {
                    theta = phi_wall;
                }
            }
            if theta >= st && theta <= ex {
                let (e, k) = density(&c.material, theta);
                edge += e;
                cut += k;
            }
        }
    }
    (edge * dz, cut * dz)
}

/// Force history over one period (Eq. 14 summed over teeth and `slices` midpoint axial slices),
/// `samples` cells per period; each sample is the exact average of the force over its sample
/// interval (module doc). `samples` and `slices` are raised to at least 1. Call
/// [`CuttingConditions::validate`] first: invalid input gives meaningless (possibly NaN) values.
pub fn force_history(c: &CuttingConditions, samples: usize, slices: usize) -> ForceHistory {
    let samples = samples.max(1);
    let slices = slices.max(1);
    let tool = &c.tool;
    let uniform = tool.is_uniform_pitch();
    let period = if uniform { TAU / tool.teeth.max(1) as f64 } else { TAU };
    let step = period / samples as f64;
    let window = c.window();
    let kappa = tool.lag_rate();
    let (dz, heights) = slice_layout(c.engagement.axial_depth, slices);
    let slice_heights: Vec<f64> = heights.collect();

    let mut edge = vec![Vector3::zeros(); samples];
    let mut per_feed = vec![Vector3::zeros(); samples];
    for &z in &slice_heights {
        for &pj in &tool.pitch {
            let phase = wrap_tau(pj - kappa * z);
            for k in 0..samples {
                // Cell bounds computed the same way for neighbours, so the cells tile exactly.
                let u = k as f64 * step + phase;
                let v = (k + 1) as f64 * step + phase;
                let (e, f) = cell_integral(&c.material, window, u, v);
                edge[k] += e;
                per_feed[k] += f;
            }
        }
    }
    let scale = dz / step;
    for (e, f) in edge.iter_mut().zip(per_feed.iter_mut()) {
        *e *= scale;
        *f *= scale;
    }

    // Wall generation: phi + pitch_j - kappa z = phi_wall (mod 2 pi).
    let (phi_wall, wall_normal_y) = wall_generation(c);
    let teeth_events = if uniform { tool.pitch.len().min(1) } else { tool.pitch.len() };
    let mut surface_generation = Vec::with_capacity(slices * teeth_events);
    for (i, &z) in slice_heights.iter().enumerate() {
        for (j, &pj) in tool.pitch.iter().enumerate().take(teeth_events) {
            let mut angle = (phi_wall - pj + kappa * z).rem_euclid(period);
            if angle >= period {
                angle = 0.0;
            }
            // Tolerance of 1e-9 cell so that an event on a cell start (up to rounding) maps to it.
            let mut sample = (angle / step + 1e-9).floor() as usize;
            if sample >= samples {
                sample = 0;
                angle = 0.0;
            }
            let (edge_force, per_feed_force) = force_parts_at(c, angle, slices, Some(i));
            surface_generation.push(SurfaceGeneration { z, sample, wall_normal_y, tooth: j, angle, edge_force, per_feed_force });
        }
    }

    let (st, ex) = c.window();
    ForceHistory {
        period_angle: period,
        edge,
        per_feed,
        feed_per_tooth: c.feed_per_tooth,
        surface_generation,
        slice_heights,
        chip_thickness_ratio: chip_thickness_ratio(st, ex),
        mean_torque: mean_spindle_torque_parts(c),
    }
}

/// Closed-form period-average force [N] for the engagement window `[phi_st, phi_ex]` (Altintas,
/// *Manufacturing Automation*, 2nd ed., Eq. 2.24 family): the slice forces integrated over the
/// window, times `N / (2 pi)`, times `a_p`:
///
/// ```text
/// Fx = N a/(2pi) [ f_z/4 (K_tc cos 2phi - K_rc (2phi - sin 2phi)) - K_te sin phi + K_re cos phi ]
/// Fy = N a/(2pi) [ f_z/4 (K_tc (2phi - sin 2phi) + K_rc cos 2phi) - K_te cos phi - K_re sin phi ]
/// Fz = N a/(2pi) [ -f_z K_ac cos phi + K_ae phi ]            each evaluated from phi_st to phi_ex
/// ```
///
/// Valid for any helix and any pitch: over a full period the window average does not depend on
/// the phase `pitch_j - 2 tan(beta) z / D`, so every slice has the same mean.
pub fn mean_force_closed_form(c: &CuttingConditions) -> Vector3<f64> {
    let (edge, cut) = mean_force_closed_form_parts(c);
    edge + cut * c.feed_per_tooth
}

/// [`mean_force_closed_form`] split into (edge part [N], cutting part per unit f_z [N/m]).
pub fn mean_force_closed_form_parts(c: &CuttingConditions) -> (Vector3<f64>, Vector3<f64>) {
    let m = &c.material;
    let (st, ex) = c.window();
    let scale = c.tool.teeth as f64 * c.engagement.axial_depth / TAU;
    let cut = |phi: f64| {
        let (s2, c2) = (2.0 * phi).sin_cos();
        Vector3::new(
            0.25 * (m.k_tc * c2 - m.k_rc * (2.0 * phi - s2)),
            0.25 * (m.k_tc * (2.0 * phi - s2) + m.k_rc * c2),
            -m.k_ac * phi.cos(),
        )
    };
    let edge = |phi: f64| {
        let (s, co) = phi.sin_cos();
        Vector3::new(-m.k_te * s + m.k_re * co, -m.k_te * co - m.k_re * s, m.k_ae * phi)
    };
    ((edge(ex) - edge(st)) * scale, (cut(ex) - cut(st)) * scale)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    const D16: f64 = 0.016;
    const AP: f64 = 0.005;
    const FZ: f64 = 0.09e-3;

    fn al7075() -> Material {
        Material::preset("al7075-t6").expect("preset")
    }

    fn conditions(teeth: usize, helix_deg: f64, a_e: f64, mode: MillingMode) -> CuttingConditions {
        CuttingConditions {
            tool: Tool::uniform("test", D16, teeth, helix_deg.to_radians()),
            material: al7075(),
            engagement: Engagement { axial_depth: AP, radial_depth: a_e, mode },
            feed_per_tooth: FZ,
        }
    }

    /// Per-component relative check, with a floor at `1e-3 |want|` for near-zero components.
    fn assert_close(got: Vector3<f64>, want: Vector3<f64>, rel: f64, what: &str) {
        let floor = 1e-3 * want.norm();
        for a in 0..3 {
            let tol = rel * want[a].abs().max(floor);
            assert!(
                (got[a] - want[a]).abs() <= tol,
                "{what}: axis {a}: got {:.15e}, want {:.15e} (diff {:.3e}, tol {:.3e})",
                got[a],
                want[a],
                got[a] - want[a],
                tol
            );
        }
    }

    /// Hand formula of Eq. 14 for one straight tooth at immersion `phi` over depth `a` (test oracle).
    fn hand_force(m: &Material, a: f64, f: f64, phi: f64) -> Vector3<f64> {
        let h = f * phi.sin();
        let ft = a * (m.k_tc * h + m.k_te);
        let fr = a * (m.k_rc * h + m.k_re);
        let fa = a * (m.k_ac * h + m.k_ae);
        Vector3::new(-ft * phi.cos() - fr * phi.sin(), ft * phi.sin() - fr * phi.cos(), fa)
    }

    #[test]
    fn presets_are_converted_to_si() {
        let m = al7075();
        assert_eq!(m.k_tc, 796e6);
        assert_eq!(m.k_rc, 168.8e6);
        assert_eq!(m.k_ac, 222e6);
        assert_eq!(m.k_te, 27.7e3);
        assert_eq!(m.k_re, 26.6e3);
        assert_eq!(m.k_ae, 0.7e3);
        assert_eq!(Material::preset_ids().len(), 4);
        for id in Material::preset_ids() {
            let m = Material::preset(id).expect("every listed id is a preset");
            assert_eq!(&m.id, id);
            m.validate().expect("presets are valid");
            let placeholder = m.origin.contains("placeholder");
            assert_eq!(placeholder, *id == "aisi1045" || *id == "ti6al4v", "{id}: {}", m.origin);
        }
        assert_eq!(Material::preset("AL7075-T6"), Some(al7075()));
        assert!(Material::preset("unobtainium").is_none());
        let t = Tool::r390_016();
        assert_eq!((t.diameter, t.teeth), (0.016, 2));
        assert!((t.helix.to_degrees() - 10.0).abs() < 1e-12);
        let t = Tool::end_mill_10mm();
        assert_eq!((t.diameter, t.teeth), (0.010, 2));
        assert!((t.helix.to_degrees() - 30.0).abs() < 1e-12);
        assert!(t.is_uniform_pitch());
    }

    #[test]
    fn slotting_mean_matches_textbook_closed_form() {
        let m = al7075();
        let n = 2.0;
        let (a, f) = (AP, FZ);
        let want = Vector3::new(
            -(n * a * m.k_rc / 4.0) * f - n * a * m.k_re / PI,
            (n * a * m.k_tc / 4.0) * f + n * a * m.k_te / PI,
            (n * a * m.k_ac / PI) * f + n * a * m.k_ae / 2.0,
        );
        for helix in [0.0, 30.0] {
            for mode in [MillingMode::Up, MillingMode::Down] {
                let c = conditions(2, helix, D16, mode);
                c.validate().unwrap();
                for (samples, slices) in [(360, 20), (97, 13), (7, 3)] {
                    let h = force_history(&c, samples, slices);
                    assert_eq!(h.len(), samples);
                    assert!((h.period_angle - PI).abs() < 1e-15);
                    assert_close(h.mean(), want, 1e-9, &format!("slot helix {helix} {mode:?} {samples}x{slices}"));
                }
                assert_close(mean_force_closed_form(&c), want, 1e-12, "closed form slotting");
            }
        }
    }

    /// Independent brute-force oracle: midpoint rule in phi of the hand formula over the
    /// engagement window (window from the textbook acos formula), times N/(2 pi). Straight teeth:
    /// the mean does not depend on the helix. Integrating over the window rather than over the
    /// revolution keeps the edge-force jumps at the window ends out of the quadrature error.
    fn brute_mean(c: &CuttingConditions, points: usize) -> Vector3<f64> {
        let d = c.tool.diameter;
        let a_e = c.engagement.radial_depth;
        let x = (1.0 - 2.0 * a_e / d).acos();
        let (st, ex) = match c.engagement.mode {
            MillingMode::Up => (0.0, x),
            MillingMode::Down => (PI - x, PI),
        };
        let w = (ex - st) / points as f64;
        let mut sum = Vector3::zeros();
        for i in 0..points {
            let phi = st + (i as f64 + 0.5) * w;
            sum += hand_force(&c.material, c.engagement.axial_depth, c.feed_per_tooth, phi);
        }
        sum * w * c.tool.teeth as f64 / TAU
    }

    #[test]
    fn partial_immersion_mean_matches_closed_form_and_quadrature() {
        for mode in [MillingMode::Up, MillingMode::Down] {
            for a_e in [1e-3, 3e-3, 8e-3, 14e-3] {
                for teeth in [2, 3] {
                    let c0 = conditions(teeth, 0.0, a_e, mode);
                    let closed = mean_force_closed_form(&c0);
                    let brute = brute_mean(&c0, 200_000);
                    assert_close(closed, brute, 1e-8, &format!("closed vs brute {mode:?} a_e {a_e} N {teeth}"));
                    for helix in [0.0, 10.0, 30.0, 45.0] {
                        let c = conditions(teeth, helix, a_e, mode);
                        c.validate().unwrap();
                        let h = force_history(&c, 256, 25);
                        let what = format!("history vs closed {mode:?} a_e {a_e} N {teeth} helix {helix}");
                        assert_close(h.mean(), closed, 1e-9, &what);
                    }
                }
            }
        }
    }

    #[test]
    fn non_uniform_pitch_mean_matches_closed_form() {
        let mut c = conditions(2, 30.0, 5e-3, MillingMode::Down);
        c.tool.pitch = vec![0.0, 0.9 * PI];
        assert!(!c.tool.is_uniform_pitch());
        let h = force_history(&c, 500, 17);
        assert!((h.period_angle - TAU).abs() < 1e-15);
        assert_close(h.mean(), mean_force_closed_form(&c), 1e-9, "variable pitch");
        // Two wall events per slice, one per tooth.
        assert_eq!(h.surface_generation.len(), 2 * 17);
        let mut shifted = conditions(3, 0.0, 5e-3, MillingMode::Up);
        shifted.tool.pitch.iter_mut().for_each(|p| *p += 0.3);
        assert!(shifted.tool.is_uniform_pitch());
    }

    #[test]
    fn instantaneous_straight_tooth_equals_hand_formula() {
        let m = al7075();
        // One straight tooth in a slot: force at exact angles.
        let c = conditions(1, 0.0, D16, MillingMode::Up);
        for phi in [0.3, 0.7, 1.5, 2.9] {
            let got = instantaneous_force(&c, phi, 7);
            assert_close(got, hand_force(&m, AP, FZ, phi), 1e-12, &format!("phi {phi}"));
        }
        assert_eq!(instantaneous_force(&c, 4.0, 7), Vector3::zeros());
        // Two teeth: the second is out of the slot when the first is in it.
        let c2 = conditions(2, 0.0, D16, MillingMode::Up);
        assert_close(instantaneous_force(&c2, 0.7, 5), hand_force(&m, AP, FZ, 0.7), 1e-12, "2 teeth");
        assert_close(instantaneous_force(&c2, 0.7 + PI, 5), hand_force(&m, AP, FZ, 0.7), 1e-12, "2 teeth, tooth 1");
        // With a helix and one slice, the slice at z = a_p/2 lags by 2 tan(beta)/D * a_p/2.
        let c3 = conditions(1, 30.0, D16, MillingMode::Up);
        let lag = 2.0 * 30f64.to_radians().tan() / D16 * AP / 2.0;
        assert_close(instantaneous_force(&c3, 1.0, 1), hand_force(&m, AP, FZ, 1.0 - lag), 1e-12, "helix lag");
    }

    #[test]
    fn cell_average_equals_integral_of_hand_formula() {
        let m = al7075();
        let c = conditions(1, 0.0, D16, MillingMode::Up);
        let h = force_history(&c, 360, 4);
        assert!((h.period_angle - TAU).abs() < 1e-15);
        let step = h.sample_step();
        for k in [0usize, 40, 179, 200] {
            // Composite Simpson over the cell of the hand formula (smooth inside the window).
            let n = 200;
            let (a, b) = (k as f64 * step, (k + 1) as f64 * step);
            let w = (b - a) / n as f64;
            let mut s = Vector3::zeros();
            for i in 0..=n {
                let coef = if i == 0 || i == n {
                    1.0
                } else if i % 2 == 1 {
                    4.0
                } else {
                    2.0
                };
                let phi = a + i as f64 * w;
                let f = if phi <= PI { hand_force(&m, AP, FZ, phi) } else { Vector3::zeros() };
                s += f * coef;
            }
            let want = s * (w / 3.0) / step;
            if k < 180 {
                assert_close(h.force(k), want, 1e-12, &format!("cell {k}"));
            } else {
                assert_eq!(h.force(k), Vector3::zeros());
            }
        }
    }

    #[test]
    fn helical_cell_average_matches_quadrature_of_instantaneous() {
        let c = conditions(3, 30.0, 6e-3, MillingMode::Down);
        let slices = 9;
        let h = force_history(&c, 64, slices);
        let step = h.sample_step();
        let sub = 4000;
        let scale = mean_force_closed_form(&c).norm();
        for k in 0..h.len() {
            let mut s = Vector3::zeros();
            for i in 0..sub {
                s += instantaneous_force(&c, (k as f64 + (i as f64 + 0.5) / sub as f64) * step, slices);
            }
            let want = s / sub as f64;
            assert!((h.force(k) - want).norm() <= 1e-4 * scale, "cell {k}: {:?} vs {want:?}", h.force(k));
        }
    }

    #[test]
    fn forces_are_affine_in_feed() {
        let mut c = conditions(3, 20.0, 4e-3, MillingMode::Up);
        let a = 0.05e-3;
        c.feed_per_tooth = a;
        let ha = force_history(&c, 120, 10);
        c.feed_per_tooth = 2.0 * a;
        let h2a = force_history(&c, 120, 10);
        let scale = ha.peak().norm();
        for k in 0..ha.len() {
            let (f0, fa, f2a) = (ha.force_at_feed(k, 0.0), ha.force(k), h2a.force(k));
            assert!(((f2a - fa) - (fa - f0)).norm() <= 1e-12 * scale, "sample {k}");
            assert!((ha.force_at_feed(k, 2.0 * a) - f2a).norm() <= 1e-12 * scale, "sample {k}");
        }
        assert!((ha.mean_at_feed(2.0 * a) - h2a.mean()).norm() <= 1e-12 * scale);
    }

    #[test]
    fn engagement_windows() {
        let close = |(a, b): (f64, f64), (c, d): (f64, f64)| (a - c).abs() < 1e-15 && (b - d).abs() < 1e-15;
        assert!(close(engagement_window(D16, D16 / 2.0, MillingMode::Up), (0.0, PI / 2.0)));
        assert!(close(engagement_window(D16, D16 / 2.0, MillingMode::Down), (PI / 2.0, PI)));
        for mode in [MillingMode::Up, MillingMode::Down] {
            assert!(close(engagement_window(D16, D16, mode), (0.0, PI)));
            assert!(close(engagement_window(D16, 2.0 * D16, mode), (0.0, PI)));
        }
        // a_e = D/4 (2 mm of 8 mm radius): cos(phi_ex) = 1 - 2 a_e/D = 1/2.
        assert!(close(engagement_window(D16, D16 / 4.0, MillingMode::Up), (0.0, PI / 3.0)));
        assert!(close(engagement_window(D16, D16 / 4.0, MillingMode::Down), (2.0 * PI / 3.0, PI)));
        assert_eq!(MillingMode::from_name("Climb"), Some(MillingMode::Down));
        assert_eq!(MillingMode::from_name("conventional"), Some(MillingMode::Up));
        assert_eq!(MillingMode::from_name("sideways"), None);
    }

    /// Oracle: scan the samples for the one whose interval contains a tooth passing `phi_wall`.
    fn scan_event(h: &ForceHistory, pitch: &[f64], kappa: f64, z: f64, phi_wall: f64) -> Vec<usize> {
        let step = h.sample_step();
        (0..h.len())
            .filter(|&k| {
                pitch.iter().any(|&p| {
                    let start = k as f64 * step + p - kappa * z;
                    (phi_wall - start).rem_euclid(TAU) < step
                })
            })
            .collect()
    }

    #[test]
    fn surface_generation_follows_helix_lag() {
        // Straight teeth, up milling: the wall (+y) is generated at phi = 0, sample 0, every height.
        let c = conditions(2, 0.0, 3e-3, MillingMode::Up);
        let h = force_history(&c, 180, 10);
        assert_eq!(h.surface_generation.len(), 10);
        for (s, &z) in h.surface_generation.iter().zip(&h.slice_heights) {
            assert_eq!((s.sample, s.wall_normal_y, s.z), (0, 1.0, z));
        }
        // Helix 30 deg: upper slices lag, so they reach the wall later in the period.
        for (mode, phi_wall, normal) in [(MillingMode::Up, 0.0, 1.0), (MillingMode::Down, PI, -1.0)] {
            for teeth in [2, 3] {
                let c = conditions(teeth, 30.0, 3e-3, mode);
                let h = force_history(&c, 720, 10);
                let kappa = c.tool.lag_rate();
                assert!(kappa * AP < h.period_angle, "no wrap within the depth for this check");
                let mut last = None;
                for s in &h.surface_generation {
                    assert_eq!(s.wall_normal_y, normal);
                    assert_eq!(scan_event(&h, &c.tool.pitch, kappa, s.z, phi_wall), vec![s.sample], "z {}", s.z);
                    if let Some(prev) = last {
                        assert!(s.sample > prev, "z {}: sample {} after {prev}", s.z, s.sample);
                    }
                    last = Some(s.sample);
                    assert!(s.angle >= h.sample_angle(s.sample) && s.angle < h.sample_angle(s.sample + 1));
                }
            }
        }
        // Slotting: the down-milling side (phi = pi, wall on -y).
        let h = force_history(&conditions(2, 0.0, D16, MillingMode::Up), 90, 3);
        assert!(h.surface_generation.iter().all(|s| s.wall_normal_y == -1.0 && s.sample == 0));
    }

    /// The force stored with a wall-generation event is Eq. 14 at the event angle, whatever the
    /// sampling: per slice `k` the one engaged tooth sits at `theta_k = phi_wall - kappa (z_k - z)`
    /// (helix lag from the generating height `z`), chip thickness `f_z sin(theta_k)` (the other
    /// tooth is outside the window for these depths).
    #[test]
    fn wall_generation_force_is_eq14_at_the_event_angle() {
        let m = al7075();
        let slices = 9;
        let dz = AP / slices as f64;
        for (mode, a_e, phi_wall) in [(MillingMode::Down, 8e-3, PI), (MillingMode::Up, 8e-3, 0.0), (MillingMode::Down, 3e-3, PI)]
        {
            let c = conditions(2, 30.0, a_e, mode);
            let (st, ex) = c.window();
            let kappa = c.tool.lag_rate();
            for samples in [32, 4096] {
                let h = force_history(&c, samples, slices);
                assert_eq!(h.surface_generation.len(), slices);
                for g in &h.surface_generation {
                    let mut want = Vector3::zeros();
                    for &zk in &h.slice_heights {
                        let theta = phi_wall - kappa * (zk - g.z);
                        if theta >= st - 1e-12 && theta <= ex + 1e-12 {
                            want += hand_force(&m, dz, FZ, theta);
                        }
                    }
                    let what = format!("{mode:?} a_e {a_e} samples {samples} z {}", g.z);
                    assert_close(g.force_at_feed(FZ), want, 1e-12, &what);
                    // The cutting part alone (f_z = 0 leaves the edge forces).
                    assert_close(g.force_at_feed(0.0) + g.per_feed_force * FZ, want, 1e-12, &what);
                }
            }
        }
    }

    /// Oracles of the feed-schedule limits: the cutting part of the mean spindle power is the
    /// specific cutting energy times the removal rate, `K_tc a_p a_e v_f` (whatever mode, helix
    /// and depth), and the largest chip thickness per f_z is the radial chip-thinning factor
    /// `sqrt(1 - (1 - 2 a_e/D)^2)` below half immersion, 1 above.
    #[test]
    fn spindle_power_and_chip_thinning_match_closed_forms() {
        let m = al7075();
        for (mode, a_e) in
            [(MillingMode::Down, 0.5e-3), (MillingMode::Up, 3e-3), (MillingMode::Down, 12e-3), (MillingMode::Up, 16e-3)]
        {
            let c = conditions(2, 30.0, a_e, mode);
            let h = force_history(&c, 16, 4);
            let rpm = 11000.0;
            let v_f = FZ * 2.0 * rpm / 60.0;
            let cut = h.mean_power(FZ, rpm) - h.mean_power(0.0, rpm);
            let want = m.k_tc * AP * a_e * v_f;
            assert!((cut - want).abs() <= 1e-9 * want, "{mode:?} a_e {a_e}: {cut} vs {want} W");
            // Edge part: K_te times the edge length in contact per second (R (ex - st) per tooth pass).
            let (st, ex) = c.window();
            let edge_want = m.k_te * AP * (D16 / 2.0) * (ex - st) * 2.0 * rpm / 60.0;
            assert!((h.mean_power(0.0, rpm) - edge_want).abs() <= 1e-9 * edge_want);
            let r = 1.0 - 2.0 * a_e / D16;
            let thin = if a_e < D16 / 2.0 { (1.0 - r * r).sqrt() } else { 1.0 };
            assert!((h.chip_thickness_ratio - thin).abs() < 1e-12, "{mode:?} a_e {a_e}: {} vs {thin}", h.chip_thickness_ratio);
        }
    }

    #[test]
    fn validate_rejects_bad_input_with_units() {
        let good = conditions(2, 30.0, 3e-3, MillingMode::Up);
        good.validate().unwrap();
        let err = |f: &dyn Fn(&mut CuttingConditions)| {
            let mut c = good.clone();
            f(&mut c);
            c.validate().expect_err("must be rejected")
        };
        let e = err(&|c| c.engagement.axial_depth = 0.0);
        assert!(e.contains("axial depth") && e.contains("a_p") && e.contains(" m"), "{e}");
        let e = err(&|c| c.engagement.axial_depth = -1e-3);
        assert!(e.contains("a_p"), "{e}");
        let e = err(&|c| c.engagement.radial_depth = 0.0);
        assert!(e.contains("a_e") && e.contains(" m"), "{e}");
        let e = err(&|c| c.engagement.radial_depth = 0.02);
        assert!(e.contains("a_e") && e.contains("mm") && e.contains("diameter"), "{e}");
        let e = err(&|c| c.feed_per_tooth = f64::NAN);
        assert!(e.contains("f_z") && e.contains("NaN") && e.contains(" m"), "{e}");
        let e = err(&|c| c.tool = Tool::uniform("t0", D16, 0, 0.0));
        assert!(e.contains("teeth") && e.contains("t0"), "{e}");
        let e = err(&|c| c.tool.diameter = f64::NAN);
        assert!(e.contains("diameter") && e.contains(" m"), "{e}");
        let e = err(&|c| c.tool.helix = 90f64.to_radians());
        assert!(e.contains("helix") && e.contains("deg"), "{e}");
        let e = err(&|c| {
            c.tool.pitch.pop();
        });
        assert!(e.contains("pitch"), "{e}");
        let e = err(&|c| c.material.k_tc = f64::INFINITY);
        assert!(e.contains("K_tc") && e.contains("N/m^2"), "{e}");
        let e = err(&|c| c.material.k_re = f64::NAN);
        assert!(e.contains("K_re") && e.contains("N/m"), "{e}");
    }

    #[test]
    fn helpers_and_serde_shape() {
        assert!((tooth_passing_frequency(11000.0, 2) - 366.666_666_666_666_7).abs() < 1e-9);
        assert!((spindle_period(15915.494) - 60.0 / 15915.494).abs() < 1e-15);
        // `docs/data.md` case: 2500 mm/min at 15915.494 rpm, 2 teeth -> 0.0785 mm per tooth.
        let fz = feed_per_tooth(2.5 / 60.0, 15915.494, 2);
        assert!((fz - 2500.0 / (15915.494 * 2.0) * 1e-3).abs() < 1e-15);
        let h = force_history(&conditions(2, 10.0, 3e-3, MillingMode::Down), 8, 2);
        assert_eq!(h.slice_heights, vec![0.25 * AP, 0.75 * AP]);
        assert!(!h.is_empty());
        assert!((h.sample_angle(4) - PI / 2.0).abs() < 1e-15);
    }
}
