//! Yaskawa INFORM jobs (`.JBI`, YRC1000 / DX200 / DX100 / NX100): lossless reader and
//! format-preserving writer for the common motion model ([`super`]).
//!
//! # Job layout read
//! ```text
//! /JOB
//! //NAME POCKET
//! //POS
//! ///NPOS 3,0,0,0,0,0            counts C, BC, EC, P, BP, EX
//! ///USER 1                      user frame of the following USER positions
//! ///TOOL 1                      tool of the following positions
//! ///POSTYPE USER                PULSE | BASE | ROBOT | USER
//! ///RECTAN                      or ///PULSE
//! ///RCONF 1,0,0,0,0,0,0,0       manipulator type (6 or more flags)
//! C00000=60.000,40.000,100.000,180.0000,0.0000,0.0000
//! //INST
//! ///DATE 2024/03/11 09:42      kept verbatim, like ///COMM, ///ATTR, ////FRAME, ///GROUP1, ///LVARS
//! NOP
//! MOVJ C00000 VJ=25.00
//! MOVL C00001 V=20.0 PL=3
//! END
//! ```
//! The pseudo-instructions of `//POS` are state: each holds for the position lines after it,
//! up to the next one of its kind (Yaskawa job data format, NX100 manual HW0481924 section 4.1.3).
//!
//! # Positions
//! - Cartesian (`///RECTAN`, `///POSTYPE BASE|ROBOT|USER`): `x,y,z` in mm and `Rx,Ry,Rz` in
//!   degrees; the orientation is the Yaskawa convention: fixed-axis rotations applied about X,
//!   then Y, then Z, `R = Rz(Rz) * Ry(Ry) * Rx(Rx)` (the "Yaskawa pose format" documented e.g. by
//!   the rc_visard / Basler robot-interface manuals; nalgebra's `from_euler_angles(roll, pitch,
//!   yaw)` is exactly this product). Targets become [`Target::Pose`] in metres.
//!   `BASE` and `ROBOT` positions are in [`FrameId::Base`] (`ROBOT` equals `BASE` on a cell
//!   without a base axis, a warning says so); `USER` positions are in `FrameId::Number(n)` of the
//!   `///USER n` in force. `TOOL` and `MTOOL` position types are errors.
//! - Pulses (`///PULSE`, `///POSTYPE PULSE`): six encoder counts `S,L,U,R,B,T`, converted to
//!   controller joint values `q_i = pulses_i / ppd_i` (degrees, then radians) with
//!   [`NcOptions::inform_pulses_per_degree`] (a robot parameter; a negative value counts against
//!   the axis direction). Without that option a job with PULSE positions is an error asking for it.
//! - `///RCONF`: the flags are kept verbatim in [`ArmConfiguration::raw`] (the text after
//!   `///RCONF`, e.g. `1,0,0,0,0,0,0,0`). The job-data format defines the first six:
//!   `<l>` 0 Flip / 1 No-flip, `<m>` 0 Upper arm / 1 Lower arm, `<n>` 0 Front / 1 Rear, then
//!   R >= 180, T >= 180, S >= 180 (DX100 and later write 8 or more). They are decoded into
//!   robomach's [`Configuration`] as
//!   `back = (n == 1)`, `elbow_down = (m == 1)`, `flip = (l == 0)`: robomach's `flip` is the
//!   wrist with B (q5) > 0, and the Yaskawa "Flip" form is the wrist bent to the positive B side
//!   (the natural tool-down pose of the GP225 with B < 0 is "No-flip", as in the Motoman
//!   knowledge-base job header whose tool-down point carries `RCONF 1,0,...`). The NX100
//!   operator's manual describes the Flip/No-flip type through the wrist (R-axis) position, so
//!   the `flip` mapping is the least certain of the three: check it on the teach pendant for a
//!   new robot. The R/T/S >= 180 flags have no counterpart and stay only in `raw`.
//!
//! # Motions
//! - `MOVJ C VJ=pct` -> [`Interpolation::Joint`], [`Feed::JointFraction`] (pct / 100).
//! - `MOVL C V=v` -> `Linear`; `MOVS C V=v` -> `Spline`; `V=` is a TCP speed in
//!   [`NcOptions::inform_speed_unit`] (default mm/s; cm/min the alternative) -> [`Feed::Tcp`] m/s.
//! - `MOVC`: consecutive MOVC instructions (no other move or CALL between them) form one arc run
//!   of at least three points `P1..Pk`. The motion to `P1` is a straight line (the controller
//!   moves linearly to the arc start); the motion to `Pj` (j >= 2) is [`Interpolation::Circular`]
//!   on the circle through `P(j-1), Pj, P(j+1)` (the last one through `P(k-2), P(k-1), Pk`), with
//!   `via` the point of that circle halfway (in angle) between `P(j-1)` and `Pj`, orientation
//!   slerped halfway. Runs of one or two points, PULSE points, points in different frames and
//!   collinear points are errors.
//! - Options `PL=0..8`, `CR=`, `ACC=`, `DEC=`, `UF#(n)`, `NWAIT`, `FPT`, `UNTIL ...` are read
//!   (and kept verbatim); `UF#(n)` naming another frame than the point's gives a warning.
//!   `BC`/`EC` base/station positions on a move are ignored with a warning.
//! - A move without its speed takes the speed in force: the last `V=` (`VJ=` for MOVJ) of an
//!   earlier move of the same job, or of a later `SPEED` instruction, whichever is last. A job
//!   starts with no speed in force (a called job does not inherit its caller's); a move with no
//!   speed in force is an error. [`Motion::feed_span`] points at the value in force.
//! - `CALL JOB:NAME`: the motions of job NAME (one of the further [`SourceFile`]s, found by its
//!   `//NAME`) are inlined in call order; a missing job is an error naming it, recursion is an
//!   error. An unconditional `RET` ends the job.
//! - Kept verbatim and ignored by the motion model: comments `'`, `TIMER`, `DOUT`, `WAIT`, `SET`,
//!   arithmetic, labels `*L`, ... Program flow (`JUMP`, labels, `IF`/`WHILE`/`FOR`/`SWITCH`,
//!   conditional `CALL`/`RET`) is read linearly (every instruction once, in order) with a
//!   warning; `MFRAME` and shift instructions (`SFTON`, `SFTOFF`, `MSHIFT`) give warnings (their
//!   data are position variables outside the job). `IMOV`, the `S`/`E` station and external-axis
//!   moves and position variables (`P`, `LP`, `BP`, `EX`) as targets are errors.
//!
//! # Writer ([`NcDialect::rewrite`])
//! - No edits: the files byte for byte.
//! - [`FeedEdit::Set`]: the `V=` value is replaced, written with as many decimals as the value in
//!   force has (`V=12.5` -> `V=8.3`). A motion whose speed is inherited gets its own `V=` after
//!   its target, and the next TCP move that inherited the same value gets that old value written
//!   out, so no other motion changes. MOVJ (joint speed) cannot take a TCP feed: error.
//! - [`FeedEdit::Split`]: new C points on the segment (MOVL and the straight approach to a MOVC
//!   arc: on the line, orientation slerped) or on the arc (MOVC segments: same fractions of the
//!   angle; only where every point of the run lies on one circle, else an error, since a new
//!   point would change the neighbouring arcs). Each new point gets a new move before the split
//!   one (`MOVL`, or `MOVC` on an arc) with its feed, the original move takes the last segment's
//!   feed. New moves copy the options of the original except `PL`, `CR`, `FPT` and write
//!   `PL=` of the original when it is 1..8, else `PL=1` (the split points lie on the programmed
//!   path, so rounding there keeps the path, while a fine stop would leave dwell marks).
//!   Every C index of the job is renumbered in `//POS` order so that the indices stay sequential
//!   (new points sit just before the point of the split move, under the same pseudo-instructions)
//!   and `///NPOS` gets the new C count. MOVS and MOVJ cannot be split (error).
//! - [`FeedEdit::Corrected`] (compensation): a new C point at every corrected segment end (the
//!   path point as for a split, moved by the correction in the job's frame); the segments but
//!   the last get new `MOVL` moves before the original one (options as for a split), and the
//!   original move goes to the last new point at the last feed (a `MOVC` becomes `MOVL`: the
//!   corrected points are not on a circle, so every move of a MOVC run must be corrected). The
//!   original C points stay in `//POS`. PULSE positions, MOVS and station axes are errors.
//! - [`PlacementEdit`]: user frames live in the controller (teaching them with `MFRAME` needs
//!   three taught points), so for a job whose positions are in a user frame (`///USER n` with
//!   `///POSTYPE USER`, or `UF#(n)` on a move) the writer leaves its targets unchanged and adds a
//!   file `UFRAME<n>.txt` holding the new frame as the operator enters it: origin X, Y, Z (mm)
//!   and Rx, Ry, Rz (degrees, the convention above) in the robot base, plus three teaching points
//!   ORG, XX, XY. A job without user frame has its Cartesian BASE/ROBOT targets transformed by
//!   `new_frame * old_frame^-1`; its PULSE positions are errors (they cannot follow without IK).
//!   A program using more than one user frame is an error.
//! - `max_lines_per_file`: a job longer than that becomes sub-jobs `NAME_1`, `NAME_2`, ... (each a
//!   complete job with its own `//POS` holding the points it uses, renumbered from C00000, the
//!   pseudo-instructions they need and a consistent `///NPOS`; the `//INST` header lines are
//!   copied) and a main job NAME that CALLs them in order. A MOVC run stays in one page; a move
//!   whose speed was inherited from an earlier page gets it written out. Jobs with program
//!   flow (JUMP, labels, IF, ...), a RET before the end or base/station positions cannot be
//!   paged (error), nor can a page name exceed 32 characters or collide with another job.
//!
//! INFORM jobs do not hold user-frame values (they live in the controller; `MFRAME` takes
//! position variables), so [`NcProgram::frames`] is always empty: a motion in `FrameId::Number(n)`
//! is in the job's workpiece frame (see [`super::motion_toolpath`]).
//!
//! # Robustness
//! Every diagnostic names file:line:col, shows the line and says what was expected; the reader
//! goes on after a bad line and reports all errors (at most [`MAX_ERRORS`]). No input panics;
//! C indices are at most 99999, call nesting at most [`MAX_CALL_DEPTH`], inlined motions at most
//! [`MAX_MOTIONS`], executed calls at most [`MAX_CALLS`].

mod arc;
mod lex;
mod paging;
mod read;
mod write;

#[allow(unused_imports)]
use super::{ArmConfiguration, Feed, FeedEdit, FrameId, Interpolation, Motion, PlacementEdit, Target};
use super::{DialectKind, NcDialect, NcOptions, NcProgram, ProgramEdits, SourceFile};
use crate::diagnostics::Diagnostics;
#[allow(unused_imports)]
use robomach::deviation::Configuration;

/// The Yaskawa INFORM dialect.
#[derive(Debug, Clone, Copy, Default)]
pub struct Inform;

/// The reader stops collecting after this many errors (one more says how many were dropped).
pub const MAX_ERRORS: usize = 200;
/// Most warnings kept in [`NcProgram::warnings`].
pub const MAX_WARNINGS: usize = 200;
/// Deepest `CALL` nesting.
pub const MAX_CALL_DEPTH: usize = 64;
/// Most motions of a program after inlining the called jobs.
pub const MAX_MOTIONS: usize = 50_000_000;
/// Most `CALL`s executed while inlining.
pub const MAX_CALLS: usize = 10_000_000;
/// Largest C index (`C99999`).
const MAX_C_NUMBER: u32 = 99_999;
/// Longest job name of the YRC1000.
const MAX_NAME_CHARS: usize = 32;
/// Tolerance of the one-circle test of a MOVC run before splitting it [m].
const CIRCLE_TOL: f64 = 1e-6;

impl NcDialect for Inform {
    fn kind(&self) -> DialectKind {
        DialectKind::Inform
    }

    fn parse(&self, files: Vec<SourceFile>, options: &NcOptions) -> Result<NcProgram, Diagnostics> {
        let model = read::analyse(&files, options, true)?;
        Ok(NcProgram {
            dialect: DialectKind::Inform,
            files,
            motions: model.motions,
            frames: Vec::new(),
            warnings: model.warnings,
            encoding: Default::default(),
        })
    }

    fn rewrite(&self, program: &NcProgram, edits: &ProgramEdits, options: &NcOptions) -> Result<Vec<SourceFile>, Diagnostics> {
        write::rewrite_program(program, edits, options)
    }
}

/// Fuzz entry: parse the bytes (lossy UTF-8) as one job, and on success rewrite with no edits
/// and check the output is the input.
pub fn fuzz_parse(data: &[u8]) {
    let text = String::from_utf8_lossy(data).into_owned();
    let file = SourceFile { name: "fuzz.JBI".into(), path: None, text };
    let options = NcOptions { inform_pulses_per_degree: Some([100.0, -120.0, 130.0, 90.0, 95.0, 60.0]), ..NcOptions::default() };
    if let Ok(program) = Inform.parse(vec![file], &options) {
        let out = Inform.rewrite(&program, &ProgramEdits::default(), &options);
        assert!(matches!(&out, Ok(files) if *files == program.files), "rewrite without edits must give the input back");
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests;
