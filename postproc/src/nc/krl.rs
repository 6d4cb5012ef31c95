//! KUKA KRL (`.src` + `.dat`): lossless reader and format-preserving writer.
//!
//! # Files
//! [`Krl::parse`] takes the program's files: the first is the main `.src`, its `.dat` (same file
//! stem, name ending in `.dat`; or any file whose first statement is `DEFDAT`) is usually the
//! second. More `.src`/`.dat` pairs may follow: modules the program calls (e.g. the pages that
//! [`ProgramEdits::max_lines_per_file`] writes), inlined in call order. A file named `$config.dat`
//! may be given for global points and data sets (`XHOME`, `FHOME`, `PDEFAULT`); `DECL GLOBAL`
//! declarations of any `.dat` are visible to every module.
//!
//! KRL fixes its units (mm, degrees, m/s, percent), so no [`NcOptions`] field applies.
//!
//! # Read
//! - `DEF Name( )` ... `END` (the first routine of the first file is the main program; local
//!   subprograms `DEF Sub( )` after it and other modules' main routines are followed when called
//!   without parameters, nesting at most [`MAX_CALL_DEPTH`]); `DEFFCT` bodies are skipped;
//!   `&ACCESS`/`&REL`/`&PARAM` header lines; comments and `;FOLD ... ;ENDFOLD` (folds are comments).
//! - Motions `PTP`, `LIN`, `CIRC aux, end` with approximation `C_PTP C_DIS C_VEL C_ORI`; targets
//!   as inline aggregates `{X ..,Y ..,Z ..,A ..,B ..,C ..}` (optional `S`, `T`, `E1..E6`, optional
//!   type prefix `{E6POS: ...}`), axis aggregates `{A1 ..,...,A6 ..}` (PTP only), or names of
//!   points declared in the `.dat` (`DECL E6POS XP1={...}`, also `E6AXIS`, `POS`, `AXIS`, `FRAME`,
//!   array elements `P[3]`), or assigned in the `.src` (`XP1={...}`: the value executed last is
//!   used). Points must give all six components (partial aggregates, which take the missing
//!   components from the current position, are an error). `target_span` is the point's aggregate
//!   `{...}` (in the `.dat` for declared points).
//! - Units: lengths mm, angles degrees; `A, B, C` rotate about Z, Y', X'' (KUKA: R = Rz(A)
//!   Ry(B) Rx(C)); poses in metres with nalgebra rotations. Axis values A1..A6 in degrees -> rad.
//! - Status/turn: `S` and `T` are kept verbatim in [`ArmConfiguration::raw`] (`"S 6,T 27"`). `S` is
//!   decoded into [`ArmConfiguration::decoded`] with KUKA's bit meanings: bit 0 = wrist root point
//!   in the overhead area (behind axis 1, x < 0 in the A1 frame) -> `back`; bit 1 = wrist in front
//!   of the line through A2 and A3 (A3 >= phi, the bend of the usual "elbow up" pose and of
//!   robomach's zero pose) -> `elbow_down = (bit1 == back)` (robomach counts the bend relative to the
//!   zero pose and swaps up/down behind axis 1); bit 2 = A5 < 0 -> `flip = !bit2` (robomach's flip
//!   is controller q5 > 0; at A5 = 0 exactly the two disagree, a wrist singularity). `T` (the
//!   signs of the axis angles) is not decoded: it does not change the configuration.
//! - Speeds: `$VEL.CP = v` [m/s] (a number, or a REAL variable with a value in the `.dat`),
//!   `BAS(#VEL_CP, v)` and `BAS(#CP_PARAMS, v)` (inline forms) set the TCP speed of every following
//!   LIN/CIRC until the next such statement ([`Feed::Tcp`]; `feed_span` is that value's bytes;
//!   the override `DEF_FLT_CP` is taken as 100 %). `$VEL_AXIS[n] = p`, `BAS(#VEL_PTP, p)` and
//!   `BAS(#PTP_PARAMS, p)` [%] set the PTP speed ([`Feed::JointFraction`] = p / 100, the smallest
//!   of the six axes, warning when they differ). `BAS(#INITMOV, 0)` forgets both. A LIN/CIRC
//!   without a TCP speed in force is an error; a PTP without a PTP speed gets 100 % and a warning.
//! - Frames: `$BASE = {FRAME: X ..,...}` (a frame the program defines: [`FrameId::Name`] `"$BASE"`,
//!   then `"$BASE#2"`, ... for further literal assignments, each in [`NcProgram::frames`]; the
//!   value is relative to `$WORLD`, which is taken as the robot base, i.e. `$ROBROOT = $NULLFRAME`),
//!   `BASE_DATA[n] = {...}` (defines frame [`FrameId::Number`] n), `$BASE = BASE_DATA[n]`,
//!   `BAS(#BASE, n)` and inline-form FDAT `BASE_NO n` (frame n: a controller frame unless the
//!   program assigns `BASE_DATA[n]`), `$BASE = $NULLFRAME`/`$WORLD`, `BASE_NO 0` ->
//!   [`FrameId::Base`]. Before any of these, Cartesian targets are taken in the robot base (with a
//!   warning). Tools likewise: `$TOOL = {...}` (`"$TOOL"`, `"$TOOL#2"`), `TOOL_DATA[n]`,
//!   `BAS(#TOOL, n)`, FDAT `TOOL_NO n` -> [`FrameId::Number`] (0 = flange, also `$NULLFRAME`).
//! - Inline forms (ILF): a fold `;FOLD LIN P1 Vel=2 m/s CPDAT1 ...;%{PE}...%CMOVE...%P ...` is read
//!   through its KRL lines: `LDAT_ACT=`, `PDAT_ACT=` (checked against the `.dat`'s LDAT/PDAT),
//!   `FDAT_ACT=FP1` (the `.dat`'s `DECL FDAT FP1={TOOL_NO 1,BASE_NO 1,IPO_FRAME #BASE,...}` gives
//!   tool and base), `BAS(#CP_PARAMS, 2)` (speed, tool and base of the form, as KUKA's BAS.SRC
//!   does) and the motion. The LDAT's own `VEL` is not used by conventional motions (BAS's value
//!   is). A header `Vel=` differing from the BAS value is warned about.
//! - Other statements without effect on the motions are accepted (`WAIT`, `HALT`, `$OUT[..]=`,
//!   `$APO.CDIS=`, `$ACC.CP=`, `$ORI_TYPE=`, `INTERRUPT`, `TRIGGER`, declarations, ...); calls of
//!   subprograms not in the files give one warning per name (their motions are not read).
//! - Errors (not supported, said so): `PTP_REL`/`LIN_REL`/`CIRC_REL`, spline motions (`SPTP`,
//!   `SLIN`, `SCIRC`, `SPLINE`), `CIRC ... CA`, control flow (`IF`, `FOR`, `WHILE`, `LOOP`,
//!   `SWITCH`, `GOTO`, labels, `RETURN`), geometric operators `:` in targets and `$BASE`,
//!   external TCP (`$IPO_MODE = #TCP`, `IPO_FRAME #TCP`), subprograms with parameters, points
//!   changed other than by a full aggregate. External axes `E1..E6` are kept but not modelled
//!   (warning when non-zero).
//!
//! Every diagnostic names file:line:col with the line; the reader goes on after a bad line and
//! reports all errors (at most [`MAX_ERRORS`], sorted by file and position). Caps: [`MAX_MOTIONS`];
//! executed statements at most 100 per written statement and [`MAX_EXECUTED_STATEMENTS`] (against
//! call explosions); aggregate nesting; vectors reserved from the file size are capped; numbers
//! in the file never size an allocation.
//!
//! # Write ([`Krl::rewrite`])
//! The writer reads the files again for its own tables (speed assignments, insertion points,
//! aggregate spans; a quick scan that takes poses and frames from the given [`NcProgram`]) and
//! checks that its motions are the program's (same statements), then builds text edits.
//! - No edits: the files come back byte for byte.
//! - [`FeedEdit::Set`] on a LIN/CIRC: `$VEL.CP` is modal and shared, so the writer walks the
//!   speed assignments and motions in execution order: an assignment whose first following motion
//!   gets a new speed has its value replaced in place (an inline form's BAS value together with
//!   its header `Vel=` and `%P` entry; there the form's own motion decides); elsewhere
//!   `$VEL.CP=<v>` is inserted before the motion, and the previous value is restored after an
//!   edited motion (`$VEL.CP=<old text>`, after the inline form's `;ENDFOLD`) unless the next
//!   motion gets the same value or an assignment follows. Numbers keep the decimals of the value
//!   they replace, more where needed (up to 6). Feed edits of PTP motions are errors (TCP feeds).
//! - [`FeedEdit::Split`]: new intermediate targets are written inline, one line each, right
//!   before the motion statement (inside its inline-form fold, after BAS, so tool and base are
//!   the form's): `LIN {X ..,Y ..,Z ..,A ..,B ..,C ..} C_DIS` on the straight line (orientation by
//!   slerp, `E1..E6` linear when the target has them), with `$VEL.CP=` lines as above; no `.dat`
//!   points are added, so the `.dat` needs no change. CIRC motions are split exactly on their
//!   circle: `CIRC {aux},{end} C_DIS` sub-arcs (aux at the middle of each sub-arc, end
//!   orientations by slerp), and the original statement's aux point is replaced by an inline aux
//!   point on its last sub-arc. The start of the split motion is the previous motion's target
//!   (which must be Cartesian, in the same frame or in frames the program defines, with the same
//!   tool). Generated coordinates keep the decimals of the motion's target, at least 3 (mm) and 4
//!   (degrees). With a re-placement, points generated for motions in the robot base are moved too.
//! - [`FeedEdit::Corrected`] (compensation): inline `LIN {..} C_DIS` lines to the corrected
//!   segment ends (the path point as for a split, moved by the correction in the motion's base
//!   frame), with `$VEL.CP=` lines as above; the statement itself is rewritten up to its end
//!   target as `LIN {corrected end}` (its approximation kept; a `CIRC aux, end` becomes a `LIN`:
//!   the corrected points are not on a circle). `.dat` points stay as they are (an inline-form
//!   fold's header still names them). PTP motions, axis targets and `CIRC` with `CA` are errors.
//! - Placement ([`PlacementEdit`]), with D = new * old^-1: every frame aggregate the program
//!   defines (`$BASE={...}`, `BASE_DATA[n]={...}`) gets D * value, component values replaced in
//!   place; after each statement selecting a controller base frame (`$BASE=BASE_DATA[n]`,
//!   `BAS(#BASE,n)`, an inline form's BAS call with FDAT `BASE_NO n`) a line `$BASE={FRAME: X ..,
//!   ...}` with the new frame is inserted (the controller frame is taken to be `old_frame`);
//!   targets in the robot base (`$NULLFRAME`, `BASE_NO 0`, or no base set) are transformed by D
//!   (inline aggregates and `.dat` points, each once). Axis targets stay as they are when they lie
//!   before the first or after the last Cartesian motion (home/park positions); an axis target
//!   between Cartesian motions is an error (it cannot follow without inverse kinematics). S and T
//!   of transformed targets are kept as written (LIN/CIRC ignore them; a PTP to a moved point may
//!   need new ones). Replaced values keep their decimals, at least 3 (mm) and 4 (degrees).
//! - Pages ([`ProgramEdits::max_lines_per_file`]): when a file is longer, the main routine's body
//!   from its first motion on is cut at top-level statements/folds into modules `Name_1.src` /
//!   `Name_1.dat`, ... (each `DEF Name_k( )` ... `END` with the `&` header lines and, in its
//!   `.dat`, copies of the declarations it names plus the `EXT` lines); the main program keeps
//!   what comes before and calls `Name_1( )`, `Name_2( )`, ... (system variables like `$VEL.CP`,
//!   `$BASE`, `$TOOL` carry over between modules, so a page relies on the state its predecessors
//!   set). Declarations only the pages use leave the main `.dat`; a variable the program changes
//!   at run time and several pages use would become one copy per page (points are only read).
//!   Errors: local subprograms or `.src` variables used by paged code, a program of several
//!   modules, a limit too small for a statement/fold or for the main program's prologue, program
//!   names longer than 24 characters with the suffix.
//!
//! # Edited inline forms
//! Lines the writer inserts into an inline-form fold (split points, `$BASE=`) are plain KRL; if the
//! form is later opened and changed on the pendant, the pendant regenerates the fold from its
//! header and drops them (re-run the post-processing then).

mod lex;
mod paging;
mod read;
mod write;

#[cfg(test)]
mod tests;

#[allow(unused_imports)]
use super::{ArmConfiguration, Feed, FeedEdit, FrameId, PlacementEdit};
use super::{DialectKind, NcDialect, NcOptions, NcProgram, ProgramEdits, SourceFile};
use crate::diagnostics::Diagnostics;

/// The reader stops after this many errors.
pub const MAX_ERRORS: usize = 200;
/// Most warnings kept (one more says how many were dropped).
pub const MAX_WARNINGS: usize = 200;
/// Most motions of one program (after inlining subprogram calls).
pub const MAX_MOTIONS: usize = 10_000_000;
/// Most statements executed (guards against exponential subprogram call trees).
pub const MAX_EXECUTED_STATEMENTS: usize = 50_000_000;
/// Deepest subprogram call nesting.
pub const MAX_CALL_DEPTH: usize = 32;

/// KUKA KRL dialect.
#[derive(Debug, Clone, Copy, Default)]
pub struct Krl;

impl NcDialect for Krl {
    fn kind(&self) -> DialectKind {
        DialectKind::Krl
    }

    fn parse(&self, files: Vec<SourceFile>, _options: &NcOptions) -> Result<NcProgram, Diagnostics> {
        let mut sink = read::Sink::new(&files);
        let (analysis, _) = read::analyze(&files, &mut sink, read::Mode::Model);
        let warnings = sink.finish_warnings();
        if !sink.errors.is_empty() {
            let mut all = std::mem::take(&mut sink.errors);
            // in file order, then by position (the reader finds some problems only when it runs
            // the program)
            let index = |name: &str| files.iter().position(|f| f.name == name).unwrap_or(usize::MAX);
            all.sort_by_key(|d| (index(&d.file), d.line == 0, d.line, d.column));
            all.extend(warnings);
            return Err(Diagnostics(all));
        }
        drop(sink);
        Ok(NcProgram {
            dialect: DialectKind::Krl,
            files,
            motions: analysis.motions,
            frames: analysis.frames,
            warnings,
            encoding: Default::default(),
        })
    }

    fn rewrite(&self, program: &NcProgram, edits: &ProgramEdits, options: &NcOptions) -> Result<Vec<SourceFile>, Diagnostics> {
        write::rewrite(program, edits, options)
    }
}

/// Fuzzing entry: parse the lossy UTF-8 of `data` (split at the first NUL byte into a `.src` and
/// a `.dat`) and, if it parses, check that a rewrite without edits gives the input back.
pub fn fuzz_parse(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let mut files = Vec::new();
    match text.split_once('\0') {
        Some((src, dat)) => {
            files.push(SourceFile { name: "fuzz.src".into(), path: None, text: src.to_owned() });
            files.push(SourceFile { name: "fuzz.dat".into(), path: None, text: dat.to_owned() });
        }
        None => files.push(SourceFile { name: "fuzz.src".into(), path: None, text: text.into_owned() }),
    }
    let opts = NcOptions::default();
    if let Ok(p) = Krl.parse(files.clone(), &opts) {
        let out = Krl.rewrite(&p, &ProgramEdits::default(), &opts);
        assert!(matches!(&out, Ok(f) if *f == files), "rewrite without edits changed the program");
    }
}
