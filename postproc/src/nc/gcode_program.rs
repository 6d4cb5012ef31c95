//! ISO G-code (ISO 6983 / DIN 66025, Fanuc-style) as an [`NcDialect`]: the reader of
//! [`parse_gcode`] in its NC mode, plus a format-preserving writer.
//!
//! # Reading
//! Everything the polyline reader accepts (G0-G3 with I J K or R, full circles and helices,
//! G17-G19, G90/G91, G90.1/G91.1, G20/G21/G70/G71, comments, block delete, CRLF), and:
//! - Feed modes: `G94` F in length units per minute -> [`Feed::Tcp`](super::Feed::Tcp); `G95` F per spindle
//!   revolution -> `Feed::Tcp(F * S / 60)` with the spindle speed `S` in force (no S, S0 or G96
//!   constant surface speed: an error); `G93` inverse time -> [`Feed::InverseTime`](super::Feed::InverseTime) in 1/s:
//!   `F / 60` with [`InverseTimeUnit::PerMinute`](super::InverseTimeUnit::PerMinute) (default, RS-274), `F` with `PerSecond`; in G93
//!   every feed block needs its own F. F is converted with the units of its block; a feed move
//!   whose F was given in another feed mode is an error (a new F is expected after G93/G94/G95).
//!   Rapids are [`Feed::Maximum`](super::Feed::Maximum).
//! - Work offsets `G54..G59` -> `FrameId::Number(1..6)`; before any of them the frame is G54
//!   (the power-on default of ISO controllers). Their values are not in the program unless it
//!   writes `G10 L2 P<n> X Y Z` (G90, machine coordinates; no R rotation): those become
//!   [`NcProgram::frames`] (a missing axis is 0, with a warning). `G54.1`, `G68` rotation and
//!   `G51` scaling/mirroring are errors (the coordinates would not be the programmed ones).
//! - 5-axis by tool vectors: after `G43.5` (Fanuc tool centre point control type 2; `G43.4` is
//!   accepted the same way) `I J K` on G0/G1 give the tool axis in the work frame, tip toward
//!   the spindle, normalized; omitted components are 0, a block without any keeps the previous
//!   vector (Fanuc's rule). `G49`/`G43` end the mode (axis +Z). On G2/G3, I J K stay the arc
//!   centre and the axis is kept. I J K on a straight move outside the mode are an error.
//!   Rotary axis words `A B C` are an error: their meaning depends on the machine's kinematics
//!   (table/head, directions, offsets), which this reader does not model. Siemens `A3= B3= C3=`
//!   and Heidenhain `LN` are not read.
//! - Subprograms: `M98 P<n> [L<count>]` calls the file among `files` whose first word is
//!   `O<n>` (file 0 is the main program); the subprogram runs until `M99` (or its end) with the
//!   caller's modal state (Fanuc); motions are inlined in call order, at most
//!   8 levels. The `P` packing of repeats into P (`P30001`) is
//!   not decoded: use `L`.
//! - Motions: [`Target::ToolAxis`] (tool tip in the work offset's frame \[m\], tool axis);
//!   planar arcs below a full turn are [`Interpolation::Circular`] with the point at half the
//!   sweep as `via`; helices and full circles are [`Interpolation::Helical`] (axis = the plane
//!   normal, sweep signed, positive counter-clockwise seen from the normal). G28/G30 are rapids
//!   to their intermediate point. The tool is the last `T` word. The start position before the
//!   first motion is the frame's origin.
//! - Spans: `statement` = the block's line (without line end), `feed_span` = the digits of the
//!   F word in force (sign included), `target_span` = from the first to the last of the block's
//!   X Y Z I J K R words.
//!
//! # Writing ([`NcDialect::rewrite`])
//! Text outside the edits is kept byte for byte; new lines use the file's line end; new numbers
//! follow the file's style ([`NumberStyle`]: decimals, trailing dot, leading zero) with at least
//! 3 decimals for mm (4 for inch), 6 for tool vectors, and feeds to a relative 1e-4.
//! - `FeedEdit::Set(v)`: the F in force is modal. If the F word in force is used first by this
//!   motion, its number is replaced; otherwise an F word is added to the motion's block. The
//!   next motion that used the old F gets it back (the old F word's text is added to its block),
//!   so no other motion changes. G95: `F = v * 60 / S`; G93: `F = 60 v / length` (or `v /
//!   length` per second). Rapids cannot take a feed (error).
//! - `FeedEdit::Split`: straight moves and arcs (G2/G3, helices included; not full circles) are
//!   split at the fractions of their path length: new blocks `G1|G2|G3 <axes> [I J K|R] F..` are
//!   inserted before the block, which keeps its end point and words and becomes the last piece
//!   (its F set to the last feed; under G91 its increments, under incremental centres its I J K
//!   are set for the shorter piece). The first new block repeats the modal codes the original
//!   block sets (units, distance, feed mode, work offset, plane). Tool vectors are interpolated by
//!   slerp. N numbers: if the program uses N, new blocks get numbers in the gap before the
//!   original block's number (evenly spaced); without a gap (or without a number on the block)
//!   they have none. A block that starts or ends compensation (G41/G42/G40, G43..G49) or a
//!   G28/G30 move cannot be split (error).
//! - `FeedEdit::Corrected` (compensation): a G90 G1/G2/G3 move becomes straight `G1` blocks to
//!   the corrected points (the new blocks before the original block, which is the last one:
//!   its axis words are rewritten, an arc's `G2|G3` becomes `G1` and its `I J K|R` words go).
//!   Arcs become lines because the corrected points are not on a circle. Under G90 the next
//!   uncorrected block gets the axis words whose modal value the correction moved (a block of
//!   zero length, a reorientation, stays at the corrected point). Errors:
//!   G91 (the increments of later blocks would carry the correction), rapid/home moves, an
//!   uncorrected arc or split right after a corrected move (its start moved), an F word inside
//!   the axis words of a corrected arc.
//! - `placement`: if the new work frame has no rotation (and, when the program defines frames
//!   with G10 L2, the old one neither), the work offsets are written: the program's `G10 L2`
//!   blocks get the moved values and every other work offset the motions use gets a
//!   `G10 L2 P<n> X Y Z` block (in G90, before the first motion). Otherwise (a rotation) the
//!   targets are transformed by `new * old^-1` expressed in each motion's frame: X Y Z (G90:
//!   values, adding the axes that now change; G91: rotated increments), I J K tool vectors,
//!   incremental arc centres; arcs need a rotation about their plane normal, and 3-axis programs
//!   one about Z (errors otherwise).
//! - `max_lines_per_file: Some(n)`: a longer program is split into Fanuc subprograms: the main
//!   program keeps the lines before the first motion, then calls `M98 P<k>` each page, then the
//!   lines after the last motion; page `k` is `O<k> ... M99` (with `%` lines if the main has
//!   them), numbered from the main's O number + 1 (1001 without one), named `O<k>.<ext>`. A
//!   program that already calls subprograms is not paged again (error).
//! - Edits inside a subprogram that is called more than once are errors (they would change
//!   every call).

mod interpret;
pub(crate) mod lex;
mod paging;
mod read;
mod write;

#[cfg(test)]
mod tests;

pub use interpret::{
    Arc, GcodeOptions, GcodeProgram, MAX_CHORDS_PER_ARC, MAX_ERRORS, MAX_VERTICES, MAX_WARNINGS, Plane, ReadError,
    centre_from_radius, parse_gcode, read_gcode_file,
};
pub use lex::{LexIssue, Span, Word, lex_line};
#[cfg(test)]
pub(crate) use tests::thread_cpu_seconds;
pub use write::NumberStyle;
pub(crate) use write::{FText, check_segments, error_at, ftext, slerp_axis};

use super::{DialectKind, NcDialect, NcOptions, NcProgram, ProgramEdits, SourceFile, Target};
use crate::diagnostics::Diagnostics;
use interpret::{NcSettings, interpret_nc};
use read::ParseSink;
use write::{rewrite, text_edits};

/// ISO G-code dialect (see the module documentation).
#[derive(Debug, Clone, Copy, Default)]
pub struct Gcode;

fn settings(options: &NcOptions) -> NcSettings {
    NcSettings {
        chord_tolerance: options.chord_tolerance,
        default_inch: options.default_units_inch,
        inverse_per_second: options.g93 == super::InverseTimeUnit::PerSecond,
    }
}

impl NcDialect for Gcode {
    fn kind(&self) -> DialectKind {
        DialectKind::Gcode
    }

    fn parse(&self, files: Vec<SourceFile>, options: &NcOptions) -> Result<NcProgram, Diagnostics> {
        let mut sink = ParseSink::default();
        // About one motion per line: reserve (bounded) instead of growing a large list.
        let lines: usize = files.iter().map(|f| f.text.bytes().filter(|&b| b == b'\n').count() + 1).sum();
        sink.motions.reserve(lines.min(2_000_000));
        let (warnings, _) = interpret_nc(&files, &settings(options), &mut sink)?;
        Ok(NcProgram {
            dialect: DialectKind::Gcode,
            files,
            motions: sink.motions,
            frames: sink.frames,
            warnings,
            encoding: Default::default(),
        })
    }

    fn rewrite(&self, program: &NcProgram, edits: &ProgramEdits, options: &NcOptions) -> Result<Vec<SourceFile>, Diagnostics> {
        rewrite(program, edits, options)
    }
}

/// Parse `data` (lossy UTF-8) as one G-code file; on success, rewriting with no edits must give
/// the input back (panics otherwise: for fuzzing).
pub fn fuzz_parse(data: &[u8]) {
    let text = String::from_utf8_lossy(data).into_owned();
    let files = vec![SourceFile { name: "fuzz.nc".into(), path: None, text }];
    let options = NcOptions::default();
    if let Ok(p) = Gcode.parse(files.clone(), &options) {
        assert!(p.motions.iter().all(|m| match &m.target {
            Target::ToolAxis { position, axis } => position.iter().all(|c| c.is_finite()) && (axis.norm() - 1.0).abs() < 1e-9,
            _ => false,
        }));
        let out = Gcode.rewrite(&p, &ProgramEdits::default(), &options);
        assert_eq!(out.ok(), Some(files));
        // The writer itself finds nothing to change.
        assert_eq!(text_edits(&p, &ProgramEdits::default(), &options).map(|e| e.0.len()), Ok(0));
    }
}
