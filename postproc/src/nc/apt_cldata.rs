//! APT CLDATA (cutter-location text files as CAM systems write them) as an [`NcDialect`].
//!
//! # Reading
//! A statement is a major word, optionally `/` and comma-separated parameters (numbers or
//! minor words). Words are case-insensitive; blanks are free everywhere (`GOTO / x, y, z`); a
//! line ending in `$` continues on the next line; `$$` starts a comment to the end of the line.
//! `PARTNO`, `PPRINT`, `INSERT`, `REMARK` and `PPFUN` take the rest of their line verbatim. Every
//! statement not listed below (`CUTTER`, `COOLNT`, `MACHIN`, `SELCTL`, `CLRSRF`, ...) is kept as
//! written and not interpreted.
//! - `UNITS/MM | INCHES`: lengths of the file (before it: mm, or inch with
//!   [`NcOptions::default_units_inch`], and a warning).
//! - `MULTAX[/ON|/OFF]`: noted; a `GOTO` with six values always carries `i, j, k`.
//! - `GOTO/x,y,z[,i,j,k]`: a linear motion (rapid after `RAPID`) to the tool tip `x,y,z` with
//!   the tool axis `i,j,k` (normalized; tip toward the spindle); with three values the axis stays
//!   (initially +Z, or the last `TLAXIS/i,j,k`). `FROM/x,y,z[,i,j,k]` is a rapid (the start
//!   point). `GODLTA/dx,dy,dz` moves by a delta, `GODLTA/d` along the tool axis.
//! - `RAPID`: the next motion is a rapid ([`Feed::Maximum`]).
//! - `FEDRAT/f[,MMPM|MMPR|IPM|IPR]` (minor word before or after the number): mm/min, mm per
//!   spindle revolution, inch/min, inch/rev; without a minor word, per minute in the file's units.
//!   Per revolution needs the spindle speed of `SPINDL/rpm[,RPM][,CLW|CCLW]` (`SPINDL/OFF` or a
//!   surface speed `SMM`/`SFM` make it an error). Feeds become [`Feed::Tcp`].
//! - `MOVARC/xc,yc,zc,i,j,k,r` (or `CIRCLE/...` with the same first seven values): the next
//!   `GOTO` moves on the circle with centre `xc,yc,zc`, axis `i,j,k` and radius `r`, turning
//!   right-handed about the axis (counter-clockwise seen from its tip; the CL convention of
//!   ISO 4343 / the CAM CL outputs) by up to a full turn: [`Interpolation::Circular`] (via = the
//!   point at half the sweep) or, with a height change along the axis or a full circle,
//!   [`Interpolation::Helical`]. Start and end must lie at the radius (within 1e-6 r plus the
//!   chord tolerance).
//! - `LOADTL/n`: the tool of the following motions (`FrameId::Number(n)`).
//! - `FINI` (or `END`): the end; text after it is ignored with a warning.
//! - Errors: `CYCLE` (other than `CYCLE/OFF`: its GOTOs would be hole positions) and APT source
//!   motion statements (`GOFWD`, `GOLFT`, `INDIRV`, `TLON`, ...) that are not cutter locations.
//!   `CUTCOM` gives a warning (compensation not applied).
//! - CLDATA has no frame: every target is in the part frame, `FrameId::Number(0)`.
//! - Spans: `statement` = the `GOTO` statement (all its lines), `target_span` = its parameters,
//!   `feed_span` = the number of the `FEDRAT` in force.
//!
//! # Writing
//! Text outside the edits is kept byte for byte; new statements are written as a copy of the
//! statement they stand for (the `FEDRAT` in force, the `GOTO` being split, its `MOVARC`) with
//! only the numbers changed, so spacing, case and continuation style follow the file; numbers
//! keep the decimals of the number they replace (at least 3 for mm, 4 for inch, 6 for axes).
//! - `FeedEdit::Set(v)`: the `FEDRAT` in force is replaced if this motion is its first user,
//!   else a `FEDRAT` (in the same minor unit) is inserted before the motion (before its `MOVARC`);
//!   the next motion that used the old one gets a copy of it inserted before it.
//! - `FeedEdit::Split`: `GOTO`s (after a copy of the `MOVARC` for circular motions) are inserted
//!   before the motion, each after a `FEDRAT` with its feed where it changes; tool axes by slerp.
//!   Rapids, `FROM`, `GODLTA` and full circles cannot be split (error).
//! - `FeedEdit::Corrected` (compensation): `GOTO`s to the corrected points are inserted like a
//!   split's, the motion's own `GOTO` goes to the corrected end, and the `MOVARC` of a circular
//!   motion becomes a `$$` comment (the corrected points are not on a circle: straight GOTOs).
//!   A `GODLTA` right after a corrected motion is an error (it would carry the correction).
//! - `placement`: CLDATA has no frame statement, so every `GOTO`/`FROM` (position and axis),
//!   `GODLTA` delta, `MOVARC` centre and axis and `TLAXIS` is transformed by `old^-1 * new`. A
//!   rotation that tilts the tool axis of motions without `i,j,k` (3-axis files) is an error.
//! - `max_lines_per_file`: CLDATA files are not paged (CLDATA has no subprogram call): a file
//!   longer than the limit is an error.

mod lex;
mod read;
mod write;

#[cfg(test)]
mod tests;

use super::{DialectKind, NcDialect, NcOptions, NcProgram, ProgramEdits, SourceFile, Target};
use crate::diagnostics::Diagnostics;
use read::{ParseSink, read};
use write::{rewrite, text_edits};

const MM: f64 = 1e-3;
const INCH: f64 = 25.4e-3;
/// The reader stops after this many errors.
pub const MAX_ERRORS: usize = 200;
/// Most warnings kept.
pub const MAX_WARNINGS: usize = 200;
/// Most lines of one statement (continuations).
pub const MAX_STATEMENT_LINES: usize = 1000;
/// Most parameters of one statement.
pub const MAX_PARAMETERS: usize = 10_000;
/// Most motions of one file.
pub const MAX_MOTIONS: usize = 20_000_000;

/// APT CLDATA dialect (see the module documentation).
#[derive(Debug, Clone, Copy, Default)]
pub struct AptCldata;

impl NcDialect for AptCldata {
    fn kind(&self) -> DialectKind {
        DialectKind::AptCldata
    }

    fn parse(&self, files: Vec<SourceFile>, options: &NcOptions) -> Result<NcProgram, Diagnostics> {
        let mut sink = ParseSink::default();
        let lines: usize = files.iter().map(|f| f.text.bytes().filter(|&b| b == b'\n').count() + 1).sum();
        sink.motions.reserve(lines.min(2_000_000));
        let warnings = read(&files, options, &mut sink)?;
        Ok(NcProgram {
            dialect: DialectKind::AptCldata,
            files,
            motions: sink.motions,
            frames: Vec::new(),
            warnings,
            encoding: Default::default(),
        })
    }

    fn rewrite(&self, program: &NcProgram, edits: &ProgramEdits, options: &NcOptions) -> Result<Vec<SourceFile>, Diagnostics> {
        rewrite(program, edits, options)
    }
}

/// Parse `data` (lossy UTF-8) as one CLDATA file; on success, rewriting with no edits must give
/// the input back (panics otherwise: for fuzzing).
pub fn fuzz_parse(data: &[u8]) {
    let text = String::from_utf8_lossy(data).into_owned();
    let files = vec![SourceFile { name: "fuzz.cl".into(), path: None, text }];
    let options = NcOptions::default();
    if let Ok(p) = AptCldata.parse(files.clone(), &options) {
        assert!(p.motions.iter().all(|m| match &m.target {
            Target::ToolAxis { position, axis } => position.iter().all(|c| c.is_finite()) && (axis.norm() - 1.0).abs() < 1e-9,
            _ => false,
        }));
        assert_eq!(AptCldata.rewrite(&p, &ProgramEdits::default(), &options).ok(), Some(files));
        assert_eq!(text_edits(&p, &ProgramEdits::default(), &options).map(|e| e.len()), Ok(0));
    }
}
