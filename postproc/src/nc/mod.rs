//! Robot programs and CAM toolpath exports: one motion model for every dialect, plus
//! format-preserving rewriting (as toml_edit and rowan do for TOML and syntax trees).
//!
//! A reader turns the source files of a program into an [`NcProgram`]: the untouched source
//! text and the sequence of [`Motion`]s (target pose or joints, interpolation, feed in SI, frame
//! and tool references, and the byte spans they came from). A writer takes the same program and
//! [`ProgramEdits`] (new feeds, split motions, corrected targets, a new workpiece frame, page
//! limits) and produces new files that differ from the originals only where an edit applies:
//! with no edits the output is the input, byte for byte.
//!
//! Each dialect lives in its own module and implements [`NcDialect`]. Units that depend on the
//! controller's settings are explicit [`NcOptions`], never guesses.

pub mod apt_cldata;
pub mod fanuc_ls;
pub mod gcode_program;
pub mod inform;
pub mod krl;
pub mod motion_toolpath;
pub mod program_label;
pub mod rapid;
pub mod registry;
pub mod text_edit;
pub mod text_encoding;

use crate::diagnostics::{Diagnostic, Diagnostics};
use nalgebra::{Isometry3, Unit, Vector3};
use robomach::robot::Joints;
use std::path::PathBuf;

/// One source file of a program (a KRL program is a `.src` and a `.dat`; an INFORM program may
/// be several jobs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SourceFile {
    /// File name as shown in diagnostics (and the output file name, relative).
    pub name: String,
    /// Path on disk, if read from disk.
    pub path: Option<PathBuf>,
    /// The exact text (line ends and all).
    pub text: String,
}

/// A byte range in one source file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SourceSpan {
    /// Index into [`NcProgram::files`].
    pub file: usize,
    /// Byte offset of the first byte.
    pub start: usize,
    /// Byte offset one past the last byte.
    pub end: usize,
    /// 1-based line of `start`.
    pub line: usize,
}

/// Reference to a frame or tool in a program: by number (INFORM UF#, Fanuc UFRAME_NUM, KRL
/// BASE_NO, G54 = 1 .. G59 = 6) or by name (RAPID wobjdata / tooldata).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum FrameId {
    /// Numbered frame.
    Number(u32),
    /// Named frame.
    Name(String),
    /// The robot base (no user frame).
    Base,
}

/// Controller configuration flags of a Cartesian target, kept verbatim for writing back and
/// decoded where the dialect documents them.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ArmConfiguration {
    /// The flags as written (e.g. INFORM `RCONF=1,0,0,0,0,0,0,0`, RAPID `[0,-1,0,1]`).
    pub raw: String,
    /// Decoded robomach configuration, where the dialect's flags map onto it.
    pub decoded: Option<robomach::deviation::Configuration>,
}

/// Where a motion goes.
#[derive(Debug, Clone, PartialEq)]
pub enum Target {
    /// A full tool pose in the motion's frame [m, rotation], with configuration flags.
    Pose { pose: Isometry3<f64>, configuration: Option<ArmConfiguration> },
    /// Controller joint values [rad] (converted from pulses/degrees by the reader).
    Joints(Joints),
    /// Tool-tip position [m] and tool axis (tip toward spindle) in the part frame, rotation about
    /// the axis free (CAM exports: G-code, APT CLDATA).
    ToolAxis { position: Vector3<f64>, axis: Unit<Vector3<f64>> },
}

/// How the controller moves to the target.
#[derive(Debug, Clone, PartialEq)]
pub enum Interpolation {
    /// Positioning at rapid speed (G0, APT RAPID).
    Rapid,
    /// Joint-interpolated (MOVJ, PTP, MoveJ, MoveAbsJ, Fanuc J).
    Joint,
    /// Straight line of the TCP (MOVL, LIN, MoveL, Fanuc L, G1, GOTO).
    Linear,
    /// Circular through `via` (MOVC pairs, CIRC, MoveC, Fanuc C, G2/G3 with the centre,
    /// MOVARC).
    Circular {
        /// An intermediate point of the arc.
        via: Box<Target>,
    },
    /// Spline (MOVS, KRL SPL).
    Spline,
    /// Arc about an explicit axis, for what a via point cannot describe: full circles and
    /// helices (G2/G3 with a move along the plane normal, APT MOVARC with a height change).
    /// From the previous target the motion turns by `sweep` \[rad\] about the line through
    /// `centre` (the motion's frame \[m\]) along `axis`, positive right-handed about `axis`;
    /// the distance from the line and the height along it change linearly with the angle.
    /// `|sweep|` is at most 2 pi; a full circle ends where it starts.
    Helical {
        /// A point of the arc's axis \[m\].
        centre: Vector3<f64>,
        /// Direction of the arc's axis.
        axis: Unit<Vector3<f64>>,
        /// Signed angle turned \[rad\].
        sweep: f64,
    },
}

/// Programmed speed of a motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Feed {
    /// TCP speed [m/s].
    Tcp(f64),
    /// Fraction of the maximum joint speed (INFORM VJ=, Fanuc %, KRL PTP velocity) [0..1].
    JointFraction(f64),
    /// Inverse time: the motion takes `1 / value` seconds (G93).
    InverseTime(f64),
    /// The motion takes this long [s] (Fanuc `sec`, RAPID `\T`).
    Duration(f64),
    /// Rapid / controller maximum.
    Maximum,
}

/// One motion of a program.
#[derive(Debug, Clone, PartialEq)]
pub struct Motion {
    /// Interpolation.
    pub interpolation: Interpolation,
    /// Target.
    pub target: Target,
    /// Speed.
    pub feed: Feed,
    /// User / work-object frame the target is expressed in.
    pub frame: FrameId,
    /// Tool in use.
    pub tool: Option<FrameId>,
    /// The motion statement (e.g. the `MOVL C00012 V=12.5` line without its line end).
    pub statement: SourceSpan,
    /// The bytes of the speed value to replace when the feed is edited, if written in the
    /// statement (modal speeds, e.g. KRL `$VEL.CP`, point at the assignment in force).
    pub feed_span: Option<SourceSpan>,
    /// Where the target is defined (INFORM C-line, KRL .dat declaration, RAPID robtarget).
    pub target_span: Option<SourceSpan>,
}

/// A frame whose values the program defines (INFORM MFRAME, KRL $BASE, RAPID wobjdata, G10 L2).
#[derive(Debug, Clone, PartialEq)]
pub struct FrameDefinition {
    /// Which frame.
    pub id: FrameId,
    /// Its pose in the robot base (RAPID: uframe * oframe) [m].
    pub pose: Isometry3<f64>,
    /// Where it is written.
    pub span: SourceSpan,
}

/// Which language a program is written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DialectKind {
    /// Yaskawa INFORM (.JBI).
    Inform,
    /// KUKA KRL (.src + .dat).
    Krl,
    /// ABB RAPID (.mod / .prg).
    Rapid,
    /// Fanuc TP (.LS).
    FanucLs,
    /// ISO G-code.
    Gcode,
    /// APT CLDATA.
    AptCldata,
}

/// A parsed program: the untouched sources and the motion model.
#[derive(Debug, Clone, PartialEq)]
pub struct NcProgram {
    /// Dialect.
    pub dialect: DialectKind,
    /// Source files, unchanged.
    pub files: Vec<SourceFile>,
    /// Motions in execution order (called jobs/subprograms inlined in call order).
    pub motions: Vec<Motion>,
    /// Frames defined in the program.
    pub frames: Vec<FrameDefinition>,
    /// Warnings (things ignored or assumed).
    pub warnings: Vec<Diagnostic>,
    /// How the files' bytes map to their text (set by the reader of the bytes,
    /// [`registry::read_program`]; UTF-8 for text given as strings). Writers of the files
    /// encode them back the same way.
    pub encoding: text_encoding::TextEncoding,
}

/// Controller settings that the program text does not say (documented defaults, never guesses).
#[derive(Debug, Clone, PartialEq)]
pub struct NcOptions {
    /// INFORM `V=` unit (controller parameter): default mm/s.
    pub inform_speed_unit: InformSpeedUnit,
    /// INFORM pulses per degree per axis for PULSE positions (robot parameter); `None` = PULSE
    /// positions are an error that asks for it.
    pub inform_pulses_per_degree: Option<[f64; 6]>,
    /// G93 inverse-time variant.
    pub g93: InverseTimeUnit,
    /// Arc chord tolerance for linearization [m].
    pub chord_tolerance: f64,
    /// Fanuc: position register `PR[k]` that the writer may overwrite to set a user frame for a
    /// placement edit (`PR[k,1..6]=...`, `UFRAME[n]=PR[k]`). Position registers are global to the
    /// controller, so only the site knows a free one: `None` (default) makes a placement of a
    /// program that uses a user frame an error that asks for it.
    pub fanuc_frame_register: Option<u32>,
    /// Length unit of a program that does not select one (G-code before any G20/G21/G70/G71,
    /// an APT CLDATA file without UNITS): inch if true, mm if false (default).
    pub default_units_inch: bool,
    /// KRL: the controller's `$config.dat` (global points and data sets such as `XHOME`,
    /// `FHOME`, `PDEFAULT`) to read with a `.src` program; `None` (default) reads a
    /// `$config.dat` beside the program when there is one ([`registry::read_program`]).
    pub krl_config_dat: Option<PathBuf>,
}

/// Unit of INFORM `V=`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InformSpeedUnit {
    /// 0.1 mm/s resolution, written in mm/s (the YRC default; one major CAM writes CAM feed / 60).
    MillimetresPerSecond,
    /// cm/min (another controller setting; some CAM posts write it).
    CentimetresPerMinute,
}

/// G93 dialects.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InverseTimeUnit {
    /// F = 1 / minutes per block (ISO/RS-274 standard).
    PerMinute,
    /// F = 1 / seconds per block.
    PerSecond,
}

impl Default for NcOptions {
    fn default() -> Self {
        NcOptions {
            inform_speed_unit: InformSpeedUnit::MillimetresPerSecond,
            inform_pulses_per_degree: None,
            g93: InverseTimeUnit::PerMinute,
            chord_tolerance: 0.01e-3,
            fanuc_frame_register: None,
            default_units_inch: false,
            krl_config_dat: None,
        }
    }
}

/// A new feed for one motion.
#[derive(Debug, Clone, PartialEq)]
pub enum FeedEdit {
    /// One new TCP feed [m/s] for the whole motion.
    Set(f64),
    /// Split the motion where the schedule changes: segments in order, each ending at a fraction
    /// of the motion's path length (increasing, the last 1.0) with its TCP feed [m/s].
    Split(Vec<FeedSegment>),
    /// Replace the motion by straight moves (deflection compensation): segments in order, each
    /// ending at a fraction of the motion's path length (increasing, the last 1.0) at the point
    /// of the original path there (on the arc for circular motions), moved by its
    /// [`TargetCorrection`], at its TCP feed [m/s]. The last segment ends at the motion's own
    /// target, corrected. Circular motions become linear moves (the corrected points are not on
    /// a circle). Corrections apply to the targets as read, before a placement edit.
    Corrected(Vec<CorrectedSegment>),
}

/// A small rigid correction of a TCP target, expressed in the frame the motion's target is
/// written in (the dialect's user / work-object / base frame as read, before any placement
/// edit): the corrected pose is `p + translation`, orientation `rotation * R` (rotation about
/// the TCP, axes of that frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetCorrection {
    /// Translation [m].
    pub translation: Vector3<f64>,
    /// Rotation about the TCP.
    pub rotation: nalgebra::UnitQuaternion<f64>,
}

impl TargetCorrection {
    /// A pure translation [m].
    pub fn translation(t: Vector3<f64>) -> Self {
        TargetCorrection { translation: t, rotation: nalgebra::UnitQuaternion::identity() }
    }

    /// The corrected pose of `pose` (both in the target's frame).
    pub fn apply(&self, pose: &Isometry3<f64>) -> Isometry3<f64> {
        Isometry3::from_parts((pose.translation.vector + self.translation).into(), self.rotation * pose.rotation)
    }
}

/// One segment of a corrected motion ([`FeedEdit::Corrected`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorrectedSegment {
    /// Path-length fraction of the original motion at which the segment ends (0 < f <= 1).
    pub end_fraction: f64,
    /// TCP feed [m/s].
    pub feed: f64,
    /// Correction of the segment's end point.
    pub correction: TargetCorrection,
}

/// Check a corrected motion's segments: fractions increasing in (0, 1], the last 1, feeds
/// positive and finite, corrections finite.
pub fn check_corrected_segments(segments: &[CorrectedSegment]) -> Result<(), String> {
    let plain: Vec<FeedSegment> = segments.iter().map(|s| FeedSegment { end_fraction: s.end_fraction, feed: s.feed }).collect();
    gcode_program::check_segments(&plain)?;
    for s in segments {
        let q = s.correction.rotation.coords;
        if !(s.correction.translation.iter().all(|v| v.is_finite()) && q.iter().all(|v| v.is_finite())) {
            return Err(format!("target correction at fraction {}: expected finite values", s.end_fraction));
        }
    }
    Ok(())
}

/// Relative difference below which a new TCP feed is the programmed one (the last digits of a
/// feed read from text and converted to m/s).
pub const SAME_FEED: f64 = 1e-9;

/// Whether `v` [m/s] is the TCP feed `motion` is programmed with: a [`FeedEdit::Set`] to it
/// changes nothing (and is no edit: no byte of the program changes).
pub fn is_programmed_feed(motion: &Motion, v: f64) -> bool {
    matches!(motion.feed, Feed::Tcp(f) if (v - f).abs() <= SAME_FEED * f.abs())
}

/// One segment of a split motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeedSegment {
    /// Path-length fraction at which the segment ends (0 < f <= 1).
    pub end_fraction: f64,
    /// TCP feed [m/s].
    pub feed: f64,
}

/// What a rewrite changes.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ProgramEdits {
    /// New feeds by motion index.
    pub feeds: std::collections::BTreeMap<usize, FeedEdit>,
    /// New workpiece placement: the pose of the program's user/work frame in the robot base.
    /// Written as the dialect's frame where the program has one, else the targets are
    /// transformed.
    pub placement: Option<PlacementEdit>,
    /// Split into pages (main program calling them) above this many lines per file.
    pub max_lines_per_file: Option<usize>,
}

/// A re-placed setup.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlacementEdit {
    /// The workpiece frame the program was written for, in the robot base.
    pub old_frame: Isometry3<f64>,
    /// The new workpiece frame in the robot base.
    pub new_frame: Isometry3<f64>,
}

/// A dialect: reader and format-preserving writer.
pub trait NcDialect: Sync {
    /// Which dialect.
    fn kind(&self) -> DialectKind;
    /// Parse the program's files (all errors collected; warnings in the program).
    fn parse(&self, files: Vec<SourceFile>, options: &NcOptions) -> Result<NcProgram, Diagnostics>;
    /// Write the program with `edits` applied. With empty edits the result equals
    /// `program.files` byte for byte.
    fn rewrite(&self, program: &NcProgram, edits: &ProgramEdits, options: &NcOptions) -> Result<Vec<SourceFile>, Diagnostics>;
}
