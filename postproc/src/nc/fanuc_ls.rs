//! Fanuc TP ASCII programs (`.LS`): lossless reader and format-preserving writer.
//!
//! # Layout read
//! `/PROG name [type]`, `/ATTR` (header fields; `LINE_COUNT = n;` is kept up to date by the
//! writer), optional `/APPL`, `/MN` with the statements, `/POS` with the positions, `/END`.
//! A statement starts with `n:` (or a bare `:`) and ends with `;` at the end of a physical line;
//! a circular move continues on the next physical line (`C P[2]` / `    :  P[3] 25mm/sec CNT100 ;`).
//!
//! # Statements
//! - Motions `J`, `L`, `C` with targets `P[n]` / `P[n:label]` (the values come from `/POS`),
//!   speeds `n%` (J only), `mm/sec`, `cm/min`, `inch/min`, `deg/sec`, `sec`, `msec`, `max_speed`,
//!   termination (`FINE`, `CNTn`, `CDn`, ...) and motion options kept verbatim.
//! - `UFRAME_NUM=n`, `UTOOL_NUM=n`: modal (and global to the controller, so they carry into and
//!   out of called programs). Motions take `FrameId::Number(n)` (`n = 0`, the world frame, is
//!   `FrameId::Base`) and `tool = Some(Number(n))`. Before any `UFRAME_NUM`/`UTOOL_NUM` a motion
//!   takes the `UF`/`UT` of its position. A position whose `UF` differs from the `UFRAME_NUM` in
//!   force gives a warning (its values are taken in the frame in force, as the controller does).
//! - `UFRAME[n]=PR[k]`: a frame definition (`NcProgram::frames`) when all six elements of `PR[k]`
//!   are set by constants earlier in the same file (`PR[k,i]=value`, after an optional
//!   `PR[k]=LPOS-LPOS`); otherwise kept verbatim with a warning (the values are the controller's).
//! - `CALL NAME`: when `NAME` is the `/PROG` of one of the files, its motions are inlined in call
//!   order (the programs that no other file calls are the main programs, run in file order);
//!   other calls give a warning. `END` ends the program (or returns from a called one).
//! - Everything else (comments `!...`, disabled lines `//...`, I/O, `WAIT`, registers, ...) is
//!   kept verbatim without effect; `JMP`/`IF`/`SELECT`/`FOR` give a warning: motions are taken
//!   in the order written.
//!
//! # Targets and conventions
//! - Cartesian positions `X, Y, Z` [mm] and `W, P, R` [deg], rotations about the fixed X, Y and Z
//!   axes of the user frame, applied in that order: `R = Rz(r) * Ry(p) * Rx(w)` (Fanuc
//!   operator manual, "XYZWPR" position data), i.e. `UnitQuaternion::from_euler_angles(w, p, r)`.
//! - `CONFIG : 'N U T, 0, 0, 0'` is kept verbatim in [`ArmConfiguration::raw`] and decoded by the
//!   letters' documented meaning: `F`/`N` wrist flip / no flip -> `flip`, `U`/`D` elbow up / down
//!   -> `elbow_down`, `T`/`B` arm toward (front) / back -> `back`. The turn numbers stay in `raw`.
//!   Fanuc's no-flip is the natural tool-down pose of a milling robot, as robomach's `noflip`.
//! - Joint positions `J1..J6` [deg] become controller joint values [rad] as written (Fanuc's J2/J3
//!   coupling is the robot model's business). Extended axes (`E1..`, groups `GP2..`) are ignored
//!   with a warning.
//! - Speeds in SI: `mm/sec` x 1e-3, `cm/min` / 6000, `inch/min` x 0.0254 / 60 -> `Feed::Tcp`; `%` ->
//!   `Feed::JointFraction`; `sec`/`msec` -> `Feed::Duration`; `deg/sec` -> `Feed::Duration` of the
//!   rotation angle from the previous Cartesian target at that speed (a warning when the
//!   orientation does not change; an error when the start is not a Cartesian target);
//!   `max_speed` -> `Feed::Maximum`; register speeds (`R[n]`, named speeds) of a J motion ->
//!   `JointFraction(1)` with a warning, of an L/C motion an error.
//! - Position register targets `PR[n]` and indirect `P[R[n]]`: their values are not in the
//!   program, the motion is left out of the model with a warning.
//! - Not supported (errors): `A` (circular arc) motions, motion options that move the target by
//!   values not in the program (`INC`, `Offset`, `Tool_Offset`, `VOFFSET`).
//!
//! # Writer
//! - Feed edits replace the speed value in the line's unit: `mm/sec`, `cm/min`, `inch/min` are
//!   written with the decimals the file uses for that unit (integers unless the file itself writes
//!   decimals, e.g. `12.5mm/sec`), rounded to nearest and at least one unit of the last digit.
//!   Integers are what the teach pendant writes and every controller reads, so they are the safe
//!   default (a 1 mm/s resolution); a file that already writes decimals shows that its controller
//!   reads them. Lines in `deg/sec`, `sec`, `msec` or `max_speed` get a TCP speed `v mm/sec` (the
//!   whole speed is replaced). J motions cannot take a TCP feed (error).
//! - Splits insert `L` (or `C`) lines before the motion with new `P[]` numbers above the largest
//!   in the file, appended at the end of `/POS` (each a copy of the end point's entry with new
//!   values, same `UF`/`UT`/`CONFIG`); the motion's own line stays last with the last feed.
//!   Intermediate lines end with `CNT100` (the points are on the path) and keep only the options
//!   `ACC`, `Wjnt`, `RTCP`, `COORD`, `PTH`. Statements after an insertion are renumbered and
//!   `LINE_COUNT` is updated; existing `P[]` numbers are never changed. Circular splits are exact:
//!   each sub-arc gets a via at its middle; the original via entry takes the last sub-arc's via
//!   when no other statement uses it.
//! - Corrected motions (compensation, `FeedEdit::Corrected`): a new `P[]` (like a split's) at
//!   every corrected segment end; `L` lines to all but the last are inserted before the motion,
//!   whose own line goes to the last one with the last feed (its own termination kept). A `C`
//!   statement becomes one `L` line (the corrected points are not on a circle). J motions, joint
//!   positions and `PR[]` targets are errors.
//! - Placement: a user frame `n` is written as `PR[k]=LPOS-LPOS`, `PR[k,1..6]=x,y,z,w,p,r` and
//!   `UFRAME[n]=PR[k]` inserted before the first statement that uses frame `n`, with `k` from
//!   [`NcOptions::fanuc_frame_register`] (required: position registers are global); a frame the
//!   program already defines that way is edited in place. This keeps the program
//!   self-contained: no operator step can be forgotten, and re-reading it gives the new frame.
//!   Targets in the world frame (`UFRAME_NUM=0`) are transformed by `new * old^-1`; joint targets
//!   there are an error. Joint targets of user-frame programs are not moved (joint moves do not
//!   follow frames on the controller either).
//! - Pages: a file with more than `max_lines_per_file` statements becomes the main program of the
//!   same name calling `NAME_1`, `NAME_2`, ... (`CALL NAME_1 ;`), each a complete program with
//!   its `/ATTR` (copied, `LINE_COUNT` set), the statements and the `/POS` entries it uses (same
//!   numbers). Pages after the first restate the `UFRAME_NUM`/`UTOOL_NUM` in force. Programs with
//!   jumps, labels or an `END` before the last statement cannot be paged (error).
//!
//! Every diagnostic names file:line:col; parsing goes on after a bad statement and reports all
//! errors (at most [`MAX_ERRORS`]).

mod lex;
mod paging;
mod read;
mod write;

#[allow(unused_imports)]
use super::ArmConfiguration;
use super::{DialectKind, NcDialect, NcOptions, NcProgram, ProgramEdits, SourceFile};
use crate::diagnostics::Diagnostics;

/// The reader stops collecting errors after this many.
pub const MAX_ERRORS: usize = 200;
/// Most warnings kept; the rest are counted in a last warning.
pub const MAX_WARNINGS: usize = 200;
/// Deepest nesting of `CALL`s followed.
pub const MAX_CALL_DEPTH: usize = 32;
/// Most motions of a program (calls inlined); more is an error.
pub const MAX_MOTIONS: usize = 20_000_000;
/// Most statements executed while inlining calls; more is an error.
const MAX_STEPS: usize = 100_000_000;
/// Most physical lines of one statement or one position entry.
const MAX_PHYSICAL_LINES: usize = 64;
/// Most segments of one split motion.
const MAX_SEGMENTS: usize = 10_000;

const MM: f64 = 1e-3;
const INCH: f64 = 25.4e-3;

/// Fanuc TP ASCII programs (`.LS`).
#[derive(Debug, Clone, Copy, Default)]
pub struct FanucLs;

impl NcDialect for FanucLs {
    fn kind(&self) -> DialectKind {
        DialectKind::FanucLs
    }

    fn parse(&self, files: Vec<SourceFile>, _options: &NcOptions) -> Result<NcProgram, Diagnostics> {
        let a = read::analyse(&files);
        if !a.errors.is_empty() {
            return Err(Diagnostics(a.errors));
        }
        Ok(NcProgram {
            dialect: DialectKind::FanucLs,
            files,
            motions: a.motions,
            frames: a.frames,
            warnings: a.warnings,
            encoding: Default::default(),
        })
    }

    fn rewrite(&self, program: &NcProgram, edits: &ProgramEdits, options: &NcOptions) -> Result<Vec<SourceFile>, Diagnostics> {
        write::rewrite_program(program, edits, options)
    }
}

/// Fuzz entry: parse the bytes (lossy UTF-8) and, when they parse, check that a rewrite without
/// edits gives them back byte for byte.
pub fn fuzz_parse(data: &[u8]) {
    let text = String::from_utf8_lossy(data).into_owned();
    let files = vec![SourceFile { name: "fuzz.LS".into(), path: None, text }];
    let opts = NcOptions::default();
    if let Ok(p) = FanucLs.parse(files.clone(), &opts) {
        let out = FanucLs.rewrite(&p, &ProgramEdits::default(), &opts);
        assert_eq!(out.ok(), Some(files), "rewrite without edits must give the input back");
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests;
