//! The job file (TOML): robot, tool, table, placement, material, operations, tolerance and
//! outputs. Lengths in the file are mm, angles degrees, feeds mm/min; [`Job::load`] converts to
//! the SI model of the core. Unknown keys and bad values are errors naming the key and the file.
//!
//! ```toml
//! title = "Bracket finishing"
//! material = "al7075-t6"
//! tolerance_mm = 0.1
//! [robot]
//! preset = "gp225"                 # or: urdf = "robots/gp225.urdf"
//! [tool]
//! preset = "r390-016"              # or diameter_mm / teeth / helix_deg
//! length_mm = 300
//! [table]
//! position_mm = [1900, 0, 650]
//! [placement]
//! x_mm = 0
//! [[operation]]
//! program = "finish.nc"
//! axial_depth_mm = 10
//! radial_depth_mm = 1
//! mode = "climb"
//! spindle_rpm = 11000
//! ```

use crate::diagnostics::locate;
use crate::inputs::urdf::{UrdfOptions, read_urdf_file};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use robomach::cell::{Cell, Placement, RotaryTable};
use robomach::deviation::Configuration;
use robomach::milling_forces::{Engagement, Material, MillingMode, Tool};
use robomach::quasi_static::{PathSettings, SingularityThresholds};
use robomach::robot::{Joints, NJ, Robot};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Error loading a job file: names the file and, where known, line:column and the key.
#[derive(Debug)]
pub struct JobError {
    /// The job file.
    pub file: PathBuf,
    /// Line and column (1-based) where the TOML parser located the problem.
    pub position: Option<(usize, usize)>,
    /// What is wrong (with the key path and the expected value).
    pub message: String,
}

impl std::fmt::Display for JobError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.position {
            Some((line, col)) => write!(f, "{}:{line}:{col}: {}", self.file.display(), self.message),
            None => write!(f, "{}: {}", self.file.display(), self.message),
        }
    }
}
impl std::error::Error for JobError {}

/// The file as written (mm, deg).
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct JobFile {
    /// Title shown in reports.
    pub title: Option<String>,
    /// Material id of the built-in table (see `robomach materials`) or a custom table.
    pub material: Option<MaterialSpec>,
    /// Deviation tolerance [mm] (default 0.1).
    pub tolerance_mm: Option<f64>,
    /// What the tolerance is checked against: "mean" (period-mean deviation, default) or
    /// "peak" (per-tooth-period peak, the quasi-static upper bound).
    pub tolerance_metric: Option<String>,
    /// Robot.
    #[serde(default)]
    pub robot: RobotSpec,
    /// Tool.
    #[serde(default)]
    pub tool: ToolSpec,
    /// Rotary table.
    #[serde(default)]
    pub table: TableSpec,
    /// Workpiece placement.
    #[serde(default)]
    pub placement: PlacementSpec,
    /// IK branch and path settings.
    #[serde(default)]
    pub path: PathSpec,
    /// Machining operations, in order.
    #[serde(default)]
    pub operation: Vec<OperationSpec>,
    /// Outputs.
    #[serde(default)]
    pub output: OutputSpec,
    /// Process-planning optimization (`robomach optimize`).
    #[serde(default)]
    pub optimize: OptimizeSpec,
    /// Controller settings the program text does not say.
    #[serde(default)]
    pub program: ProgramSpec,
    /// The dynamic model (`simulate --dynamic`, `modes`, `frf`; see `dynamic_model`).
    #[serde(default)]
    pub dynamics: crate::inputs::dynamics::DynamicsSpec,
    /// The spindle's limits.
    #[serde(default)]
    pub spindle: SpindleSpec,
}

/// `[program]`: controller settings of robot programs (explicit, never guessed).
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ProgramSpec {
    /// INFORM `V=` unit: "mm/s" (default) or "cm/min".
    pub inform_speed_unit: Option<String>,
    /// INFORM pulses per degree per axis (needed for PULSE positions).
    pub inform_pulses_per_degree: Option<[f64; 6]>,
    /// Fanuc position register the writer may use to set a user frame.
    pub fanuc_frame_register: Option<u32>,
    /// G93 inverse time: "per-minute" (default) or "per-second".
    pub g93: Option<String>,
    /// Length unit of a program that does not select one: "mm" (default) or "inch".
    pub default_units: Option<String>,
    /// KRL: the controller's `$config.dat`, relative to the job file (default: the one beside
    /// the program, if any).
    pub krl_config_dat: Option<PathBuf>,
}

/// `[optimize]`: placement search, feed scheduling and compensation settings.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct OptimizeSpec {
    /// "max" or "mean" of the predicted deviation (default "max").
    pub objective: Option<String>,
    /// Placement search range on the table, x [mm] (default: derived from the plate and the
    /// robot's reach).
    pub x_range_mm: Option<[f64; 2]>,
    /// y [mm] (default: as x).
    pub y_range_mm: Option<[f64; 2]>,
    /// Part rotation range [deg] (default [-180, 180]).
    pub rotation_range_deg: Option<[f64; 2]>,
    /// Rotation about the tool axis [deg] (default [-30, 30]).
    pub tool_spin_range_deg: Option<[f64; 2]>,
    /// Coarse grid steps for x, y, rotation, spin (default [5, 5, 8, 3]).
    pub coarse_steps: Option<[usize; 4]>,
    /// Upper deviation tolerance [mm] (default: tolerance_mm).
    pub upper_tolerance_mm: Option<f64>,
    /// Lower limit of the published schedule [mm] (default: half the upper).
    pub lower_limit_mm: Option<f64>,
    /// Deviation classes of the published clustering (default 4).
    pub clusters: Option<usize>,
    /// Most Eq. 17 passes of the published schedule, each on the re-predicted deviations
    /// (default PUBLISHED_PASSES; 1 applies the equation once).
    pub published_passes: Option<usize>,
    /// Tool feed-per-tooth range [mm] (default [0.01, 0.2]).
    pub feed_per_tooth_mm: Option<[f64; 2]>,
    /// TCP acceleration limit [m/s^2] (default 2; the GP225's are not published).
    pub tcp_acceleration: Option<f64>,
    /// Fraction of the joint speed limits the schedule may use (default 0.8).
    pub joint_speed_fraction: Option<f64>,
    /// Compute a deflection-compensated toolpath (default true).
    pub compensate: Option<bool>,
    /// Largest accepted ratio of the scheduled to the programmed feed-move time (default
    /// [`DEFAULT_MAX_CYCLE_TIME_RATIO`]; `optimize --max-cycle-time-ratio` overrides it).
    pub max_cycle_time_ratio: Option<f64>,
}

/// Default `[optimize] max_cycle_time_ratio`: the feed schedule may make the feed moves at most
/// 1.5 times longer than programmed.
pub const DEFAULT_MAX_CYCLE_TIME_RATIO: f64 = 1.5;

/// Default number of Eq. 17 passes of the published schedule (`[optimize] published_passes`).
pub const PUBLISHED_PASSES: usize = 8;

/// Optimization settings in SI.
#[derive(Debug, Clone, PartialEq)]
pub struct OptimizeSettings {
    /// Minimize the max (true) or the mean deviation.
    pub objective_max: bool,
    /// Search bounds (table frame, rad). x and y are the job's `x_range_mm` / `y_range_mm`
    /// when given (`xy_given`), else derived from the plate and the reach by `optimize`
    /// ([`robomach::placement::derived_bounds`]; the values here are then unused zeros).
    pub bounds: robomach::placement::PlacementBounds,
    /// Whether the job gave `x_range_mm` and `y_range_mm` (each).
    pub xy_given: [bool; 2],
    /// Coarse steps.
    pub coarse: [usize; 4],
    /// Upper tolerance [m].
    pub upper: f64,
    /// Lower limit [m].
    pub lower: f64,
    /// Clusters of the published schedule.
    pub clusters: usize,
    /// Most Eq. 17 passes of the published schedule.
    pub published_passes: usize,
    /// Feed limits.
    pub limits: robomach::feed_schedule::FeedLimits,
    /// Compensation on/off.
    pub compensate: bool,
}

/// `material = "id"` or a `[material]` table of coefficients.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum MaterialSpec {
    /// Built-in id.
    Id(String),
    /// Custom coefficients.
    Custom(CustomMaterial),
}

/// Custom linear edge-force coefficients (N/mm^2 and N/mm, as in docs/data.md).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CustomMaterial {
    /// Name.
    pub id: String,
    /// Cutting coefficients [N/mm^2].
    pub k_tc: f64,
    /// [N/mm^2].
    pub k_rc: f64,
    /// [N/mm^2].
    pub k_ac: f64,
    /// Edge coefficients [N/mm].
    pub k_te: f64,
    /// [N/mm].
    pub k_re: f64,
    /// [N/mm].
    pub k_ae: f64,
}

/// `[robot]`.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// Built-in preset ("gp225"); the default when no URDF is given.
    pub preset: Option<String>,
    /// URDF file (relative to the job file).
    pub urdf: Option<PathBuf>,
    /// URDF tip link (default "tool0").
    pub tip_link: Option<String>,
    /// Joint stiffness override [N m/rad].
    pub stiffness: Option<[f64; NJ]>,
    /// Joint damping override [N m s/rad].
    pub damping: Option<[f64; NJ]>,
    /// Largest TCP path speed the controller runs [mm/s] (default [`DEFAULT_MAX_TCP_SPEED_MM_S`]).
    pub max_tcp_speed_mm_s: Option<f64>,
}

/// Default `[robot] max_tcp_speed_mm_s`: a usual Cartesian speed limit of industrial robot
/// controllers for the GP225 class (an estimate: the GP225's is not published).
pub const DEFAULT_MAX_TCP_SPEED_MM_S: f64 = 1500.0;

/// `[spindle]`: the spindle's limits (both optional: no limit by default).
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SpindleSpec {
    /// Rated power [kW]: the feed schedule keeps the mean cutting power below it.
    pub max_power_kw: Option<f64>,
    /// Speed range [rev/min]: every operation's `spindle_rpm` must lie inside it.
    pub rpm_range: Option<[f64; 2]>,
}

/// `[tool]`.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ToolSpec {
    /// Built-in tool: "r390-016" (default) or "end-mill-10".
    pub preset: Option<String>,
    /// Diameter [mm].
    pub diameter_mm: Option<f64>,
    /// Number of teeth.
    pub teeth: Option<usize>,
    /// Helix angle [deg].
    pub helix_deg: Option<f64>,
    /// Tooth angular positions [deg] (variable pitch); default uniform.
    pub pitch_deg: Option<Vec<f64>>,
    /// Tool tip distance from the flange along the flange z axis [mm] (default 300).
    pub length_mm: Option<f64>,
    /// Full TCP offset in the flange frame [mm] (overrides length_mm).
    pub tcp_mm: Option<[f64; 3]>,
    /// TCP rotation in the flange frame, roll-pitch-yaw [deg].
    pub tcp_rpy_deg: Option<[f64; 3]>,
    /// Smallest chip thickness the edge cuts rather than rubs [mm] (default per preset,
    /// [`default_min_chip_thickness_mm`]): the feed schedule keeps the largest chip thickness
    /// of the engagement at or above it.
    pub min_chip_thickness_mm: Option<f64>,
    /// Spindle/holder/tool modes at the tool tip (`[[tool.modes]]`, [`crate::inputs::tool_modes`]);
    /// default: the preset's estimate.
    pub modes: Option<Vec<crate::inputs::tool_modes::ToolModeSpec>>,
}

/// Default `[tool] min_chip_thickness_mm` of a preset: about half the cutting-edge radius (the
/// minimum-chip-thickness ratio h_min / r_e of about 0.3-0.5 reported for aluminium), with edge
/// radii estimated at 20 um for the honed R390 inserts and 10 um for a ground solid-carbide end
/// mill. Estimates: set the tool maker's value where known.
pub fn default_min_chip_thickness_mm(preset: &str) -> f64 {
    match preset {
        "end-mill-10" => 0.005,
        _ => 0.010,
    }
}

/// `[table]`.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    /// Rotation centre in the robot base [mm] (default [1900, 0, 650]).
    pub position_mm: Option<[f64; 3]>,
    /// Table frame orientation in the base, roll-pitch-yaw [deg].
    pub rpy_deg: Option<[f64; 3]>,
    /// Tilt about the table x axis [deg].
    pub tilt_deg: Option<f64>,
    /// Rotation about the table z axis [deg].
    pub rotation_deg: Option<f64>,
    /// Table plate diameter [mm] (drawn in the report; default: drawn at a nominal 1000 mm).
    pub diameter_mm: Option<f64>,
}

/// `[placement]`.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct PlacementSpec {
    /// Position on the table [mm].
    pub x_mm: Option<f64>,
    /// [mm].
    pub y_mm: Option<f64>,
    /// Fixture height [mm].
    pub z_mm: Option<f64>,
    /// Rotation about the table z axis [deg].
    pub rotation_deg: Option<f64>,
}

/// `[path]`.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct PathSpec {
    /// IK branch, e.g. "front/up/noflip"; default: nearest `home_deg` at the first point.
    pub configuration: Option<String>,
    /// Reference posture [deg] (default [0, 30, 0, 0, -60, 0]).
    pub home_deg: Option<[f64; NJ]>,
    /// Margin inside the joint limits [deg].
    pub limit_margin_deg: Option<f64>,
    /// Rotation about the tool axis [deg].
    pub tool_spin_deg: Option<f64>,
    /// Toolpath sampling [mm] (default 1).
    pub sample_spacing_mm: Option<f64>,
    /// Arc chord tolerance [mm] (default 0.01).
    pub chord_tolerance_mm: Option<f64>,
    /// Singularity thresholds.
    pub singularity: Option<SingularitySpec>,
}

/// `[path.singularity]`.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SingularitySpec {
    /// [deg], default 10.
    pub wrist_deg: Option<f64>,
    /// [deg], default 5.
    pub elbow_deg: Option<f64>,
    /// [mm], default 100.
    pub shoulder_mm: Option<f64>,
}

/// `[[operation]]`.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct OperationSpec {
    /// Name shown in outputs.
    pub name: Option<String>,
    /// The program (any dialect) or Excel interchange (.xlsx), relative to the job file.
    /// Required in job files; a CAM settings file may leave it out ([`Job::for_program`]).
    pub program: Option<PathBuf>,
    /// Axial depth of cut a_p [mm].
    pub axial_depth_mm: Option<f64>,
    /// Radial depth of cut a_e [mm].
    pub radial_depth_mm: Option<f64>,
    /// "climb" / "down" or "conventional" / "up".
    pub mode: Option<String>,
    /// Spindle speed [rpm].
    pub spindle_rpm: Option<f64>,
    /// Feed override [mm/min]: replaces the program's F values.
    pub feed_mm_min: Option<f64>,
    /// Force samples per tooth period (default 32).
    pub samples_per_period: Option<usize>,
    /// Axial slices of the helix model (default 16).
    pub axial_slices: Option<usize>,
}

/// `[output]`.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Output directory (relative to the job file; default "robomach-out").
    pub directory: Option<PathBuf>,
    /// Write the Excel workbook (default true).
    pub workbook: Option<bool>,
    /// Write the CSV files (default true).
    pub csv: Option<bool>,
    /// Write the HTML report (default true).
    pub report: Option<bool>,
    /// What colours the report's deviation maps: "magnitude" (default), "x", "y" or "z".
    pub report_colour: Option<String>,
}

/// One operation in SI.
#[derive(Debug, Clone)]
pub struct Operation {
    /// Name.
    pub name: String,
    /// Program file (absolute or relative to the working directory).
    pub program: PathBuf,
    /// Engagement.
    pub engagement: Engagement,
    /// Spindle speed [rpm].
    pub spindle_rpm: f64,
    /// Feed override [m/s].
    pub feed_override: Option<f64>,
    /// Samples per tooth period.
    pub samples: usize,
    /// Axial slices.
    pub slices: usize,
}

/// What colours the toolpath in the deviation maps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DeviationColour {
    /// The deviation magnitude the tolerance is checked against (period mean or peak).
    #[default]
    Magnitude,
    /// The signed period-mean deviation along one robot-base axis (0 = x, 1 = y, 2 = z).
    Axis(usize),
}

/// A loaded, validated job in SI units.
#[derive(Debug, Clone)]
pub struct Job {
    /// Where the job came from ("<demo>" for the embedded one).
    pub source: PathBuf,
    /// Title.
    pub title: String,
    /// Robot model (stiffness overrides applied).
    pub robot: Robot,
    /// Tool geometry.
    pub tool: Tool,
    /// Work material.
    pub material: Material,
    /// Cell frames.
    pub cell: Cell,
    /// IK branch settings.
    pub path: PathSettings,
    /// Toolpath sampling [m].
    pub sample_spacing: f64,
    /// Arc chord tolerance [m].
    pub chord_tolerance: f64,
    /// Tolerance [m].
    pub tolerance: f64,
    /// What the tolerance is checked against.
    pub tolerance_metric: robomach::deviation::ToleranceMetric,
    /// Operations.
    pub operations: Vec<Operation>,
    /// Output directory.
    pub output_dir: PathBuf,
    /// Write the workbook.
    pub workbook: bool,
    /// Write CSV.
    pub csv: bool,
    /// Write the HTML report.
    pub report: bool,
    /// Colour of the report's deviation maps.
    pub report_colour: DeviationColour,
    /// Notes for the outputs (estimates, assumptions).
    pub notes: Vec<String>,
    /// Optimization settings.
    pub optimize: OptimizeSettings,
    /// Controller settings for the program readers and writers.
    pub nc_options: crate::nc::NcOptions,
    /// Rotary table plate diameter [m] (`[table] diameter_mm`), if given.
    pub table_diameter: Option<f64>,
    /// The dynamic model (`[dynamics]`).
    pub dynamics: crate::inputs::dynamics::DynamicsSettings,
    /// The spindle/holder/tool modes at the tool tip (`[[tool.modes]]` or the preset's estimate).
    pub tool_modes: crate::inputs::tool_modes::ToolModes,
}

fn rpy(r: [f64; 3]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(r[0].to_radians(), r[1].to_radians(), r[2].to_radians())
}

/// Parse a configuration label such as "front/up/noflip" (also "back/down/flip").
pub fn parse_configuration(s: &str) -> Result<Configuration, String> {
    let parts: Vec<&str> = s.split('/').map(str::trim).collect();
    let bad = || format!("expected \"front|back/up|down/noflip|flip\", got \"{s}\"");
    if parts.len() != 3 {
        return Err(bad());
    }
    let back = match parts[0] {
        "front" => false,
        "back" => true,
        _ => return Err(bad()),
    };
    let elbow_down = match parts[1] {
        "up" => false,
        "down" => true,
        _ => return Err(bad()),
    };
    let flip = match parts[2] {
        "noflip" => false,
        "flip" => true,
        _ => return Err(bad()),
    };
    Ok(Configuration { back, elbow_down, flip })
}

/// Parse a milling mode word.
pub fn parse_mode(s: &str) -> Result<MillingMode, String> {
    match s.to_ascii_lowercase().as_str() {
        "climb" | "down" => Ok(MillingMode::Down),
        "conventional" | "up" => Ok(MillingMode::Up),
        _ => Err(format!("expected \"climb\" (down) or \"conventional\" (up), got \"{s}\"")),
    }
}

/// A loader of the URDF files a job names: `(path, tip_link) -> Robot`.
pub type UrdfLoader<'a> = &'a dyn Fn(&Path, Option<&str>, Option<[f64; NJ]>) -> Result<Robot, String>;

/// The URDF loader of job files (`[robot] urdf`, [`crate::inputs::urdf`]).
pub fn urdf_loader() -> impl Fn(&Path, Option<&str>, Option<[f64; NJ]>) -> Result<Robot, String> {
    |path: &Path, tip: Option<&str>, stiffness: Option<[f64; NJ]>| {
        let opts = UrdfOptions { tip_link: tip.map(str::to_string), stiffness, ..UrdfOptions::default() };
        read_urdf_file(path, &opts).map_err(|e| e.to_string())
    }
}

/// Load a job file with the URDF loader of [`urdf_loader`].
pub fn load_job(path: &Path) -> Result<Job, String> {
    let loader = urdf_loader();
    let l: UrdfLoader<'_> = &loader;
    Job::load(path, l).map_err(|e| e.to_string())
}

impl Job {
    /// Read and validate a job file from disk.
    pub fn load(path: &Path, urdf: UrdfLoader<'_>) -> Result<Job, JobError> {
        let text = std::fs::read_to_string(path).map_err(|e| JobError {
            file: path.to_path_buf(),
            position: None,
            message: format!("cannot read: {e}"),
        })?;
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Job::from_toml(&text, path, &base, urdf)
    }

    /// Parse and validate job text; relative paths resolve against `base_dir`.
    pub fn from_toml(text: &str, file: &Path, base_dir: &Path, urdf: UrdfLoader<'_>) -> Result<Job, JobError> {
        Job::parse(text, file, base_dir, urdf, None)
    }

    /// The job of one program written by a CAM system, from a settings file (`text`, read from
    /// `file`: the keys of a job file, `[[operation]]` without `program`): the program is
    /// `program`, cut with the conditions of the settings' operation number `operation`
    /// (0-based; the last one if there are fewer; an error if there is none).
    pub fn for_program(
        text: &str,
        file: &Path,
        base_dir: &Path,
        urdf: UrdfLoader<'_>,
        program: &Path,
        operation: usize,
    ) -> Result<Job, JobError> {
        Job::parse(text, file, base_dir, urdf, Some((program, operation)))
    }

    fn parse(
        text: &str,
        file: &Path,
        base_dir: &Path,
        urdf: UrdfLoader<'_>,
        program: Option<(&Path, usize)>,
    ) -> Result<Job, JobError> {
        let err = |message: String| JobError { file: file.to_path_buf(), position: None, message };
        let raw: JobFile = toml::from_str(text).map_err(|e| {
            let msg = e.message().to_string();
            match e.span() {
                Some(span) => {
                    let (line, col, line_text) = locate(text, span.start);
                    JobError {
                        file: file.to_path_buf(),
                        position: Some((line, col)),
                        message: format!("{msg}\n    | {line_text}"),
                    }
                }
                None => err(msg),
            }
        })?;
        let mut raw = raw;
        if let Some((path, k)) = program {
            let Some(op) = raw.operation.get(k.min(raw.operation.len().saturating_sub(1))).cloned() else {
                return Err(err(
                    "operation: expected at least one [[operation]] with the cutting conditions (axial_depth_mm, radial_depth_mm, spindle_rpm)"
                        .into(),
                ));
            };
            raw.operation = vec![OperationSpec { program: Some(path.to_path_buf()), ..op }];
        }
        let dynamics = crate::inputs::dynamics::dynamics_settings_in(&raw.dynamics, text, base_dir)
            .map_err(|(message, position)| JobError { file: file.to_path_buf(), position, message })?;
        let user_tool_modes = raw.tool.modes.as_deref().map(crate::inputs::tool_modes::tool_modes).transpose().map_err(
            |(msg, span)| match span {
                Some(r) => {
                    let (line, col, line_text) = locate(text, r.start);
                    JobError {
                        file: file.to_path_buf(),
                        position: Some((line, col)),
                        message: format!("{msg}\n    | {line_text}"),
                    }
                }
                None => err(msg),
            },
        )?;
        Job::from_file(raw, file, base_dir, urdf, dynamics, user_tool_modes).map_err(err)
    }

    fn from_file(
        raw: JobFile,
        file: &Path,
        base_dir: &Path,
        urdf: UrdfLoader<'_>,
        dynamics: crate::inputs::dynamics::DynamicsSettings,
        user_tool_modes: Option<crate::inputs::tool_modes::ToolModes>,
    ) -> Result<Job, String> {
        let positive = |key: &str, v: f64, unit: &str| -> Result<f64, String> {
            if v.is_finite() && v > 0.0 { Ok(v) } else { Err(format!("{key}: expected a positive number of {unit}, got {v}")) }
        };
        let finite = |key: &str, v: f64| -> Result<f64, String> {
            if v.is_finite() { Ok(v) } else { Err(format!("{key}: expected a finite number, got {v}")) }
        };
        let finite3 = |key: &str, v: [f64; 3]| -> Result<[f64; 3], String> {
            for x in v {
                finite(key, x)?;
            }
            Ok(v)
        };
        let mut notes = Vec::new();
        // Robot
        let robot = match (&raw.robot.preset, &raw.robot.urdf) {
            (Some(_), Some(_)) => return Err("robot: give either preset or urdf, not both".into()),
            (_, Some(u)) => {
                let p = base_dir.join(u);
                urdf(&p, raw.robot.tip_link.as_deref(), raw.robot.stiffness).map_err(|e| format!("robot.urdf: {e}"))?
            }
            (Some(p), None) => {
                robot_preset(p).ok_or_else(|| format!("robot.preset: unknown preset \"{p}\": expected \"gp225\""))?
            }
            (None, None) => Robot::gp225(),
        };
        let mut robot = robot;
        if let Some(k) = raw.robot.stiffness {
            robot = robot.with_stiffness(&k).map_err(|e| format!("robot.stiffness: {e}"))?;
        } else if robot.name.contains("GP225") {
            notes.push("Joint stiffness: published Digital-Model values for a similar robot (x10^3 scale, docs/data.md); an estimate, override with robot.stiffness.".into());
        }
        if let Some(c) = raw.robot.damping {
            for (j, v) in robot.joints.iter_mut().zip(c) {
                j.damping = v;
            }
            robot.validate().map_err(|e| format!("robot.damping: {e}"))?;
        }
        // Tool
        let t = &raw.tool;
        let mut tool = match t.preset.as_deref() {
            None | Some("r390-016") => Tool::r390_016(),
            Some("end-mill-10") => Tool::end_mill_10mm(),
            Some(other) => {
                return Err(format!("tool.preset: unknown tool \"{other}\": expected \"r390-016\" or \"end-mill-10\""));
            }
        };
        if let Some(d) = t.diameter_mm {
            tool.diameter = positive("tool.diameter_mm", d, "mm")? * 1e-3;
        }
        if let Some(h) = t.helix_deg {
            tool.helix = finite("tool.helix_deg", h)?.to_radians();
        }
        if let Some(n) = t.teeth {
            if n == 0 {
                return Err("tool.teeth: expected at least 1 tooth".into());
            }
            tool = Tool::uniform(&tool.name, tool.diameter, n, tool.helix);
        }
        if let Some(p) = &t.pitch_deg {
            if p.len() != tool.teeth {
                return Err(format!("tool.pitch_deg: expected {} angles (one per tooth), got {}", tool.teeth, p.len()));
            }
            tool.pitch = p.iter().map(|v| v.to_radians()).collect();
        }
        tool.validate().map_err(|e| format!("tool: {e}"))?;
        let tool_modes = match user_tool_modes {
            Some(m) => m,
            None => {
                let preset = t.preset.as_deref().unwrap_or("r390-016");
                crate::inputs::tool_modes::preset_tool_modes(preset)
                    .ok_or_else(|| format!("tool.modes: no estimated modes for the tool \"{preset}\""))?
            }
        };
        notes.extend(tool_modes.estimate.clone());
        let tcp = match (t.tcp_mm, t.length_mm) {
            (Some(p), _) => {
                let p = finite3("tool.tcp_mm", p)?;
                Isometry3::from_parts(
                    Translation3::new(p[0] * 1e-3, p[1] * 1e-3, p[2] * 1e-3),
                    rpy(finite3("tool.tcp_rpy_deg", t.tcp_rpy_deg.unwrap_or([0.0; 3]))?),
                )
            }
            (None, l) => {
                let l = positive("tool.length_mm", l.unwrap_or(300.0), "mm")?;
                Isometry3::from_parts(
                    Translation3::new(0.0, 0.0, l * 1e-3),
                    rpy(finite3("tool.tcp_rpy_deg", t.tcp_rpy_deg.unwrap_or([0.0; 3]))?),
                )
            }
        };
        // Material
        let material = match &raw.material {
            None => Material::preset("al7075-t6").ok_or("built-in material table is missing al7075-t6")?,
            Some(MaterialSpec::Id(id)) => Material::preset(id).ok_or_else(|| {
                format!("material: unknown material \"{id}\": expected one of {}", Material::preset_ids().join(", "))
            })?,
            Some(MaterialSpec::Custom(m)) => {
                for (k, v) in
                    [("k_tc", m.k_tc), ("k_rc", m.k_rc), ("k_ac", m.k_ac), ("k_te", m.k_te), ("k_re", m.k_re), ("k_ae", m.k_ae)]
                {
                    finite(&format!("material.{k}"), v)?;
                }
                Material {
                    id: m.id.clone(),
                    k_tc: m.k_tc * 1e6,
                    k_rc: m.k_rc * 1e6,
                    k_ac: m.k_ac * 1e6,
                    k_te: m.k_te * 1e3,
                    k_re: m.k_re * 1e3,
                    k_ae: m.k_ae * 1e3,
                    origin: format!("user table in {}", file.display()),
                }
            }
        };
        if material.origin.contains("placeholder") {
            notes.push(format!("Material {}: coefficients are placeholders from typical literature ranges.", material.id));
        }
        // Cell
        let tb = &raw.table;
        let pos = finite3("table.position_mm", tb.position_mm.unwrap_or([1900.0, 0.0, 650.0]))?;
        let table = RotaryTable {
            pose: Isometry3::from_parts(
                Translation3::new(pos[0] * 1e-3, pos[1] * 1e-3, pos[2] * 1e-3),
                rpy(finite3("table.rpy_deg", tb.rpy_deg.unwrap_or([0.0; 3]))?),
            ),
            tilt: finite("table.tilt_deg", tb.tilt_deg.unwrap_or(0.0))?.to_radians(),
            rotation: finite("table.rotation_deg", tb.rotation_deg.unwrap_or(0.0))?.to_radians(),
        };
        let table_diameter = match tb.diameter_mm {
            Some(d) if d.is_finite() && d > 0.0 => Some(d * 1e-3),
            Some(d) => return Err(format!("table.diameter_mm: expected a positive diameter in mm, got {d}")),
            None => None,
        };
        let pl = &raw.placement;
        let placement = Placement {
            x: finite("placement.x_mm", pl.x_mm.unwrap_or(0.0))? * 1e-3,
            y: finite("placement.y_mm", pl.y_mm.unwrap_or(0.0))? * 1e-3,
            z: finite("placement.z_mm", pl.z_mm.unwrap_or(0.0))? * 1e-3,
            rotation: finite("placement.rotation_deg", pl.rotation_deg.unwrap_or(0.0))?.to_radians(),
        };
        let ps = &raw.path;
        let cell = Cell {
            table,
            placement,
            tcp,
            tool_spin: finite("path.tool_spin_deg", ps.tool_spin_deg.unwrap_or(0.0))?.to_radians(),
        };
        // Path
        let configuration =
            ps.configuration.as_deref().map(parse_configuration).transpose().map_err(|e| format!("path.configuration: {e}"))?;
        let home = ps.home_deg.unwrap_or([0.0, 30.0, 0.0, 0.0, -60.0, 0.0]);
        for v in home {
            finite("path.home_deg", v)?;
        }
        let sing = ps.singularity.clone().unwrap_or_default();
        let defaults = SingularityThresholds::default();
        let margin = ps.limit_margin_deg.unwrap_or(0.0);
        if !(margin.is_finite() && margin >= 0.0) {
            return Err(format!("path.limit_margin_deg: expected a number >= 0 deg, got {margin}"));
        }
        let path = PathSettings {
            limit_margin: margin.to_radians(),
            configuration,
            home: Joints::from_fn(|i, _| home[i].to_radians()),
            singularity: SingularityThresholds {
                wrist: sing
                    .wrist_deg
                    .map(|v| positive("path.singularity.wrist_deg", v, "deg"))
                    .transpose()?
                    .map_or(defaults.wrist, f64::to_radians),
                elbow: sing
                    .elbow_deg
                    .map(|v| positive("path.singularity.elbow_deg", v, "deg"))
                    .transpose()?
                    .map_or(defaults.elbow, f64::to_radians),
                shoulder: sing
                    .shoulder_mm
                    .map(|v| positive("path.singularity.shoulder_mm", v, "mm"))
                    .transpose()?
                    .map_or(defaults.shoulder, |v| v * 1e-3),
            },
        };
        let sample_spacing = positive("path.sample_spacing_mm", ps.sample_spacing_mm.unwrap_or(1.0), "mm")? * 1e-3;
        let chord_tolerance = positive("path.chord_tolerance_mm", ps.chord_tolerance_mm.unwrap_or(0.01), "mm")? * 1e-3;
        let tolerance = positive("tolerance_mm", raw.tolerance_mm.unwrap_or(0.1), "mm")? * 1e-3;
        let tolerance_metric = match raw.tolerance_metric.as_deref().unwrap_or("mean") {
            "mean" => robomach::deviation::ToleranceMetric::PeriodMean,
            "peak" => robomach::deviation::ToleranceMetric::PeriodPeak,
            other => return Err(format!("tolerance_metric: expected \"mean\" or \"peak\", got \"{other}\"")),
        };
        let report_colour = match raw.output.report_colour.as_deref().unwrap_or("magnitude") {
            "magnitude" => DeviationColour::Magnitude,
            "x" => DeviationColour::Axis(0),
            "y" => DeviationColour::Axis(1),
            "z" => DeviationColour::Axis(2),
            other => return Err(format!("output.report_colour: expected \"magnitude\", \"x\", \"y\" or \"z\", got \"{other}\"")),
        };
        // Operations
        if raw.operation.is_empty() {
            return Err("operation: expected at least one [[operation]] with a program".into());
        }
        let mut operations = Vec::new();
        for (i, o) in raw.operation.iter().enumerate() {
            let key = |k: &str| format!("operation[{i}].{k}");
            let need = |k: &str, v: Option<f64>, unit: &str| -> Result<f64, String> {
                let v = v.ok_or_else(|| format!("{}: missing (expected a positive number of {unit})", key(k)))?;
                positive(&key(k), v, unit)
            };
            let mode = parse_mode(o.mode.as_deref().unwrap_or("climb")).map_err(|e| format!("{}: {e}", key("mode")))?;
            let engagement = Engagement {
                axial_depth: need("axial_depth_mm", o.axial_depth_mm, "mm")? * 1e-3,
                radial_depth: need("radial_depth_mm", o.radial_depth_mm, "mm")? * 1e-3,
                mode,
            };
            let feed_override =
                o.feed_mm_min.map(|f| positive(&key("feed_mm_min"), f, "mm/min")).transpose()?.map(|f| f * 1e-3 / 60.0);
            let samples = o.samples_per_period.unwrap_or(32);
            let slices = o.axial_slices.unwrap_or(16);
            if !(4..=4096).contains(&samples) {
                return Err(format!("{}: expected 4..4096 samples, got {samples}", key("samples_per_period")));
            }
            if !(1..=1024).contains(&slices) {
                return Err(format!("{}: expected 1..1024 slices, got {slices}", key("axial_slices")));
            }
            operations.push(Operation {
                name: o.name.clone().unwrap_or_else(|| format!("operation {}", i + 1)),
                program: base_dir.join(o.program.as_ref().ok_or_else(|| {
                    format!("{}: missing (expected the program file, relative to the job file)", key("program"))
                })?),
                engagement,
                spindle_rpm: need("spindle_rpm", o.spindle_rpm, "rev/min")?,
                feed_override,
                samples,
                slices,
            });
        }
        let mut optimize = optimize_settings(&raw.optimize, tolerance)?;
        let chip = match t.min_chip_thickness_mm {
            Some(v) => positive("tool.min_chip_thickness_mm", v, "mm")?,
            None => default_min_chip_thickness_mm(t.preset.as_deref().unwrap_or("r390-016")),
        };
        optimize.limits.min_chip_thickness = chip * 1e-3;
        let tcp_speed = raw.robot.max_tcp_speed_mm_s.unwrap_or(DEFAULT_MAX_TCP_SPEED_MM_S);
        optimize.limits.max_tcp_speed = positive("robot.max_tcp_speed_mm_s", tcp_speed, "mm/s")? * 1e-3;
        if let Some(p) = raw.spindle.max_power_kw {
            optimize.limits.max_spindle_power = positive("spindle.max_power_kw", p, "kW")? * 1e3;
        }
        if let Some([lo, hi]) = raw.spindle.rpm_range {
            if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo <= hi) {
                return Err(format!("spindle.rpm_range: expected [min, max] rev/min with 0 <= min <= max, got [{lo}, {hi}]"));
            }
            for (i, o) in operations.iter().enumerate() {
                if !(lo..=hi).contains(&o.spindle_rpm) {
                    return Err(format!(
                        "operation[{i}].spindle_rpm: {} rev/min is outside the spindle's range spindle.rpm_range = [{lo}, {hi}]",
                        o.spindle_rpm
                    ));
                }
            }
        }
        let nc_options = nc_options(&raw.program, chord_tolerance, base_dir)?;
        let output_dir = base_dir.join(raw.output.directory.clone().unwrap_or_else(|| PathBuf::from("robomach-out")));
        Ok(Job {
            source: file.to_path_buf(),
            title: raw
                .title
                .clone()
                .unwrap_or_else(|| file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()),
            robot,
            tool,
            material,
            cell,
            path,
            sample_spacing,
            chord_tolerance,
            tolerance,
            tolerance_metric,
            operations,
            output_dir,
            workbook: raw.output.workbook.unwrap_or(true),
            csv: raw.output.csv.unwrap_or(true),
            report: raw.output.report.unwrap_or(true),
            report_colour,
            notes,
            optimize,
            nc_options,
            table_diameter,
            dynamics,
            tool_modes,
        })
    }
}

/// The controller settings of a `[program]` table and the arc chord tolerance [m] (the job's
/// `[path] chord_tolerance_mm`; the settings' relative paths are relative to `base_dir`);
/// errors name the key.
pub fn nc_options(p: &ProgramSpec, chord_tolerance: f64, base_dir: &Path) -> Result<crate::nc::NcOptions, String> {
    use crate::nc::{InformSpeedUnit, InverseTimeUnit, NcOptions};
    let inform_speed_unit = match p.inform_speed_unit.as_deref().unwrap_or("mm/s") {
        "mm/s" => InformSpeedUnit::MillimetresPerSecond,
        "cm/min" => InformSpeedUnit::CentimetresPerMinute,
        other => return Err(format!("program.inform_speed_unit: expected \"mm/s\" or \"cm/min\", got \"{other}\"")),
    };
    let g93 = match p.g93.as_deref().unwrap_or("per-minute") {
        "per-minute" => InverseTimeUnit::PerMinute,
        "per-second" => InverseTimeUnit::PerSecond,
        other => return Err(format!("program.g93: expected \"per-minute\" or \"per-second\", got \"{other}\"")),
    };
    let default_units_inch = match p.default_units.as_deref().unwrap_or("mm") {
        "mm" => false,
        "inch" => true,
        other => return Err(format!("program.default_units: expected \"mm\" or \"inch\", got \"{other}\"")),
    };
    if let Some(ppd) = p.inform_pulses_per_degree {
        if ppd.iter().any(|v| !(v.is_finite() && *v != 0.0)) {
            return Err(format!("program.inform_pulses_per_degree: expected six non-zero numbers, got {ppd:?}"));
        }
    }
    Ok(NcOptions {
        inform_speed_unit,
        inform_pulses_per_degree: p.inform_pulses_per_degree,
        g93,
        chord_tolerance,
        fanuc_frame_register: p.fanuc_frame_register,
        default_units_inch,
        krl_config_dat: p.krl_config_dat.as_ref().map(|c| base_dir.join(c)),
    })
}

fn optimize_settings(o: &OptimizeSpec, tolerance: f64) -> Result<OptimizeSettings, String> {
    let range = |key: &str, v: Option<[f64; 2]>, default: [f64; 2], scale: f64| -> Result<[f64; 2], String> {
        let r = v.unwrap_or(default);
        if !(r[0].is_finite() && r[1].is_finite() && r[0] <= r[1]) {
            return Err(format!("optimize.{key}: expected [min, max] with min <= max, got {r:?}"));
        }
        Ok([r[0] * scale, r[1] * scale])
    };
    let objective_max = match o.objective.as_deref().unwrap_or("max") {
        "max" => true,
        "mean" => false,
        other => return Err(format!("optimize.objective: expected \"max\" or \"mean\", got \"{other}\"")),
    };
    let deg = std::f64::consts::PI / 180.0;
    let upper = o.upper_tolerance_mm.map_or(tolerance, |v| v * 1e-3);
    let lower = o.lower_limit_mm.map_or(upper / 2.0, |v| v * 1e-3);
    if !(upper.is_finite() && upper > 0.0 && lower.is_finite() && lower >= 0.0 && lower < upper) {
        return Err(format!(
            "optimize: need 0 <= lower_limit_mm < upper_tolerance_mm, got {} and {} mm",
            lower * 1e3,
            upper * 1e3
        ));
    }
    let fz = range("feed_per_tooth_mm", o.feed_per_tooth_mm, [0.01, 0.2], 1e-3)?;
    if fz[0] <= 0.0 {
        return Err("optimize.feed_per_tooth_mm: the minimum must be > 0 mm".into());
    }
    let accel = o.tcp_acceleration.unwrap_or(2.0);
    let frac = o.joint_speed_fraction.unwrap_or(0.8);
    if !(accel.is_finite() && accel > 0.0) {
        return Err(format!("optimize.tcp_acceleration: expected a positive number of m/s^2, got {accel}"));
    }
    if !(frac > 0.0 && frac <= 1.0) {
        return Err(format!("optimize.joint_speed_fraction: expected 0 < f <= 1, got {frac}"));
    }
    let cycle = o.max_cycle_time_ratio.unwrap_or(DEFAULT_MAX_CYCLE_TIME_RATIO);
    if cycle.is_nan() || cycle < 1.0 {
        return Err(format!("optimize.max_cycle_time_ratio: expected a ratio >= 1 (1 = no longer than programmed), got {cycle}"));
    }
    Ok(OptimizeSettings {
        objective_max,
        bounds: robomach::placement::PlacementBounds {
            x: range("x_range_mm", o.x_range_mm, [0.0, 0.0], 1e-3)?,
            y: range("y_range_mm", o.y_range_mm, [0.0, 0.0], 1e-3)?,
            rotation: range("rotation_range_deg", o.rotation_range_deg, [-180.0, 180.0], deg)?,
            spin: range("tool_spin_range_deg", o.tool_spin_range_deg, [-30.0, 30.0], deg)?,
        },
        xy_given: [o.x_range_mm.is_some(), o.y_range_mm.is_some()],
        coarse: o.coarse_steps.unwrap_or([5, 5, 8, 3]),
        upper,
        lower,
        clusters: o.clusters.unwrap_or(4).max(1),
        published_passes: match o.published_passes {
            Some(n) if (1..=100).contains(&n) => n,
            Some(n) => return Err(format!("optimize.published_passes: expected 1 to 100 passes, got {n}")),
            None => PUBLISHED_PASSES,
        },
        // The tool's, robot's and spindle's limits are set by `Job::load` from their tables.
        limits: robomach::feed_schedule::FeedLimits {
            feed_per_tooth: fz,
            min_chip_thickness: 0.0,
            max_tcp_speed: f64::INFINITY,
            max_spindle_power: f64::INFINITY,
            max_cycle_time_ratio: cycle,
            tcp_acceleration: accel,
            joint_speed_fraction: frac,
        },
        compensate: o.compensate.unwrap_or(true),
    })
}

/// Built-in robots by preset name.
pub fn robot_preset(name: &str) -> Option<Robot> {
    match name.to_ascii_lowercase().as_str() {
        "gp225" | "motoman-gp225" | "yaskawa-gp225" => Some(Robot::gp225()),
        _ => None,
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn no_urdf(_: &Path, _: Option<&str>, _: Option<[f64; NJ]>) -> Result<Robot, String> {
        Err("no URDF in this test".into())
    }

    fn load(text: &str) -> Result<Job, JobError> {
        Job::from_toml(text, Path::new("job.toml"), Path::new("/jobs"), &no_urdf)
    }

    const MIN: &str = "[[operation]]\nprogram = \"a.nc\"\naxial_depth_mm = 5\nradial_depth_mm = 1\nspindle_rpm = 10000\n";

    #[test]
    fn minimal_job_defaults() {
        let job = load(MIN).unwrap();
        assert_eq!(job.operations.len(), 1);
        assert_eq!(job.operations[0].program, PathBuf::from("/jobs/a.nc"));
        assert!((job.operations[0].engagement.axial_depth - 5e-3).abs() < 1e-15);
        assert_eq!(job.operations[0].engagement.mode, MillingMode::Down);
        assert!((job.tolerance - 1e-4).abs() < 1e-15);
        assert_eq!(job.output_dir, PathBuf::from("/jobs/robomach-out"));
        assert!((job.cell.tcp.translation.vector.z - 0.3).abs() < 1e-15);
    }

    #[test]
    fn unknown_key_names_key_file_and_line() {
        let e = load(&format!("{MIN}axial_dept_mm = 3\n")).unwrap_err().to_string();
        assert!(e.starts_with("job.toml:6:1:"), "{e}");
        assert!(e.contains("axial_dept_mm"), "{e}");
        let e = load(&format!("[robot]\npreset = \"gp225\"\nstifness = [1,2,3,4,5,6]\n{MIN}")).unwrap_err().to_string();
        assert!(e.contains("job.toml:3:1") && e.contains("stifness"), "{e}");
    }

    #[test]
    fn bad_values_name_the_key() {
        let e = load(&MIN.replace("axial_depth_mm = 5", "axial_depth_mm = -5")).unwrap_err().to_string();
        assert!(e.contains("job.toml") && e.contains("operation[0].axial_depth_mm") && e.contains("-5"), "{e}");
        let e = load(&format!("material = \"unobtainium\"\n{MIN}")).unwrap_err().to_string();
        assert!(e.contains("material") && e.contains("al7075-t6"), "{e}");
        let e = load(&format!("[path]\nconfiguration = \"front/sideways/noflip\"\n{MIN}")).unwrap_err().to_string();
        assert!(e.contains("path.configuration"), "{e}");
        let e = load(&MIN.replace("spindle_rpm = 10000\n", "")).unwrap_err().to_string();
        assert!(e.contains("operation[0].spindle_rpm: missing"), "{e}");
        let e = load("").unwrap_err().to_string();
        assert!(e.contains("[[operation]]"), "{e}");
        let e = load(&format!("tolerance_mm = \"big\"\n{MIN}")).unwrap_err().to_string();
        assert!(e.contains("job.toml:1:"), "{e}");
        let e = load(&format!("[table]\ndiameter_mm = -800\n{MIN}")).unwrap_err().to_string();
        assert!(e.contains("table.diameter_mm") && e.contains("-800"), "{e}");
    }

    #[test]
    fn feed_schedule_limits_come_from_tool_robot_spindle_and_optimize() {
        let l = load(MIN).unwrap().optimize.limits;
        assert!((l.min_chip_thickness - 0.010e-3).abs() < 1e-18, "the R390 preset's floor");
        assert!((l.max_tcp_speed - 1.5).abs() < 1e-15 && l.max_spindle_power.is_infinite());
        assert_eq!(l.max_cycle_time_ratio, DEFAULT_MAX_CYCLE_TIME_RATIO);
        let end_mill = load(&format!("[tool]\npreset = \"end-mill-10\"\n{MIN}")).unwrap().optimize.limits;
        assert!((end_mill.min_chip_thickness - 0.005e-3).abs() < 1e-18);
        let job = load(&format!(
            "[tool]\nmin_chip_thickness_mm = 0.02\n[robot]\nmax_tcp_speed_mm_s = 500\n[spindle]\nmax_power_kw = 7.5\nrpm_range = [1000, 24000]\n[optimize]\nmax_cycle_time_ratio = 1.2\n{MIN}"
        ))
        .unwrap();
        let l = job.optimize.limits;
        assert!((l.min_chip_thickness - 0.02e-3).abs() < 1e-18 && (l.max_tcp_speed - 0.5).abs() < 1e-15);
        assert!((l.max_spindle_power - 7500.0).abs() < 1e-9 && l.max_cycle_time_ratio == 1.2);
        let e = load(&format!("[spindle]\nrpm_range = [12000, 24000]\n{MIN}")).unwrap_err().to_string();
        assert!(e.contains("operation[0].spindle_rpm") && e.contains("spindle.rpm_range"), "{e}");
        let e = load(&format!("[optimize]\nmax_cycle_time_ratio = 0.9\n{MIN}")).unwrap_err().to_string();
        assert!(e.contains("optimize.max_cycle_time_ratio") && e.contains(">= 1"), "{e}");
        let e = load(&format!("[tool]\nmin_chip_thickness_mm = -1\n{MIN}")).unwrap_err().to_string();
        assert!(e.contains("tool.min_chip_thickness_mm"), "{e}");
    }

    #[test]
    fn table_diameter_is_optional_and_in_mm() {
        assert_eq!(load(MIN).unwrap().table_diameter, None);
        let job = load(&format!("[table]\ndiameter_mm = 800\n{MIN}")).unwrap();
        assert_eq!(job.table_diameter, Some(0.8));
    }

    #[test]
    fn dynamics_table_is_read_and_bad_values_are_located() {
        assert_eq!(load(MIN).unwrap().dynamics, crate::inputs::dynamics::DynamicsSettings::default());
        let job =
            load(&format!("[dynamics]\nlinks = \"flexible\"\ndrives = \"computed-torque\"\nbandwidth_hz = 30\n{MIN}")).unwrap();
        assert!(matches!(job.dynamics.links, crate::inputs::dynamics::LinkModel::Flexible { modes: 4, .. }));
        assert!(
            matches!(job.dynamics.drives, robomach::multibody_assembly::DriveModel::ComputedTorque(g) if g.bandwidth_hz == 30.0)
        );
        let e = load(&format!("{MIN}[dynamics]\nlinks = \"flexible\"\nlink_modes = 99\n")).unwrap_err().to_string();
        assert!(e.starts_with("job.toml:8:14: dynamics.link_modes: expected 1 to 50"), "{e}");
        let e = load(&format!("[dynamics]\ndrives = \"servo\"\n{MIN}")).unwrap_err().to_string();
        assert!(e.starts_with("job.toml:2:10: dynamics.drives: expected \"brakes\" or \"computed-torque\""), "{e}");
        let e = load(&format!("[dynamics]\nlinkz = \"rigid\"\n{MIN}")).unwrap_err().to_string();
        assert!(e.starts_with("job.toml:2:1:") && e.contains("linkz"), "{e}");
        // `link` is the [[dynamics.link]] array of user links.
        let e = load(&format!("[dynamics]\nlink = \"rigid\"\n{MIN}")).unwrap_err().to_string();
        assert!(e.starts_with("job.toml:2:8:") && e.contains("expected a sequence"), "{e}");
        let e = load(&format!("[dynamics]\nsteps_per_tooth = \"many\"\n{MIN}")).unwrap_err().to_string();
        assert!(e.starts_with("job.toml:2:19:"), "{e}");
    }

    #[test]
    fn tool_modes_are_read_or_estimated_and_bad_ones_located() {
        let job = load(MIN).unwrap();
        assert_eq!(job.tool_modes, crate::inputs::tool_modes::preset_tool_modes("r390-016").unwrap());
        assert!(job.notes.iter().any(|n| n.starts_with("Tool modes: estimated")), "{:?}", job.notes);
        let modes = "[[tool.modes]]\nfrequency_hz = 1500\ndamping_ratio = 0.02\nstiffness_n_per_um = [10, 12]\n";
        let job = load(&format!("{modes}{MIN}")).unwrap();
        assert_eq!(job.tool_modes.estimate, None);
        assert_eq!(job.tool_modes.modes[0].stiffness, [Some(10e6), Some(12e6), None]);
        assert!(!job.notes.iter().any(|n| n.starts_with("Tool modes")));
        let e = load(&format!("{}{MIN}", modes.replace("0.02", "0"))).unwrap_err().to_string();
        assert!(e.starts_with("job.toml:3:17: tool.modes[0].damping_ratio: expected 0 < zeta < 1, got 0"), "{e}");
        let e = load(&format!("{}{MIN}", modes.replace("frequency_hz = 1500\n", ""))).unwrap_err().to_string();
        assert!(e.starts_with("job.toml:1:") && e.contains("frequency_hz"), "{e}");
        let e = load(&format!("{}{MIN}", modes.replace("[10, 12]", "[10, 12, 1, 1]"))).unwrap_err().to_string();
        assert!(e.starts_with("job.toml:4:22: tool.modes[0].stiffness_n_per_um: expected [x, y] or [x, y, z]"), "{e}");
        let e = load(&format!("{}{MIN}", modes.replace("stiffness_n_per_um", "stiffness_n_um"))).unwrap_err().to_string();
        assert!(e.starts_with("job.toml:4:1:") && e.contains("stiffness_n_um"), "{e}");
    }

    #[test]
    fn custom_material_and_overrides() {
        let text = format!(
            "[material]\nid = \"mine\"\nk_tc = 700\nk_rc = 200\nk_ac = 100\nk_te = 20\nk_re = 10\nk_ae = 1\n[robot]\nstiffness = [1e6,1e6,1e6,1e5,1e5,1e4]\n[tool]\ndiameter_mm = 10\nteeth = 3\n[path]\nconfiguration = \"front/up/noflip\"\n{MIN}"
        );
        let job = load(&text).unwrap();
        assert!((job.material.k_tc - 7e8).abs() < 1e-3);
        assert_eq!(job.robot.joints[5].stiffness, 1e4);
        assert_eq!(job.tool.teeth, 3);
        assert!((job.tool.diameter - 0.01).abs() < 1e-15);
        assert_eq!(job.path.configuration, Some(Configuration::default()));
    }
}
