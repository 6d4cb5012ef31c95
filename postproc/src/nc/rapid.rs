//! ABB RAPID modules (`.mod`, `.prg`, `.sys`): lossless reader and format-preserving writer.
//!
//! # Reading
//! [`parse_rapid`] (and [`Rapid`] as an [`NcDialect`]) reads one or more modules of a task
//! (`MODULE name ... ENDMODULE`, also several per file and the `%%%` header of `.prg` files;
//! LF or CRLF) and follows the motions of `PROC main` in execution order, calls of the program's
//! parameterless PROCs inlined in call order (recursion and calls nested deeper than
//! [`MAX_CALL_DEPTH`] are errors; a statement in a PROC called twice gives two motions with the
//! same `statement` span). `RETURN` ends the PROC, `EXIT` the program. Without a `main`, a
//! program with exactly one PROC starts there (with a warning).
//!
//! Motions read: `MoveL`, `MoveJ`, `MoveC`, `MoveAbsJ`, `MoveLDO`, `MoveJDO`, `MoveCDO`,
//! `MoveLSync`, `MoveJSync`, `MoveCSync`, `TriggL`, `TriggJ`, `TriggC`, with their optional
//! arguments anywhere (`\Conc`, `\ID`, `\V`, `\T`, `\Z`, `\Inpos`, `\WObj`, `\Corr`, `\TLoad`).
//! - Targets: inline robtargets `[[x,y,z],[q1,q2,q3,q4],[cf1,cf4,cf6,cfx],[eax_a,..,eax_f]]`
//!   and names of robtargets declared `CONST`/`PERS`/`VAR` (module or routine level), also
//!   elements `name{i}` of 1-dimensional arrays; `MoveAbsJ` takes jointtargets
//!   `[[j1,..,j6],[eax..]]` the same ways. Positions mm -> m; the orientation is the quaternion
//!   `[q1,q2,q3,q4]` = `[w,x,y,z]` (ABB order, scalar first, RAPID reference manual "orient"),
//!   normalized (a warning if its length is off by more than 1e-3). Joint values degrees -> rad
//!   (`Target::Joints`, ABB axis values as they are, no sign or offset mapping).
//! - Configuration: `ArmConfiguration::raw` is the confdata text as written (e.g.
//!   `[0,-1,0,1]`, cf1/cf4/cf6 are the quadrants of axes 1, 4, 6); `decoded` is filled when cfx
//!   is an integer 0..7 (serial 6-axis robots, RAPID reference manual "confdata"): bit value 4 =
//!   wrist centre behind axis 1 (`back`), 2 = wrist centre behind the lower arm (`elbow_down`),
//!   1 = axis 5 negative (`flip`: ABB's tool-down pose has axis 5 positive). Robots that do not
//!   use cfx this way should ignore `decoded`.
//! - External axes: `9E9` (any |value| >= 8.9e9) = not used; used values are kept as written
//!   and a warning says they are not modelled.
//! - Speed: `Feed::Tcp(v_tcp / 1000)` [m/s] from the speeddata: predefined `v5` .. `v7000`
//!   (v_tcp = the number, [`PREDEFINED_SPEEDS`]), `vmax` = `Feed::Maximum`, declared
//!   speeddata, inline `[v_tcp,v_ori,v_leax,v_reax]`; `\V:=v` overrides v_tcp; `\T:=t` gives
//!   `Feed::Duration(t)` (`\V`/`\T` must be plain numbers). Only v_tcp is read (the controller
//!   also limits by v_ori etc.). MoveJ/MoveAbsJ are `Interpolation::Joint` with `Feed::Tcp`
//!   (RAPID uses v_tcp for them too); MoveAbsJ's `\WObj` only affects its speed, its frame is
//!   `FrameId::Base`.
//! - `feed_span` = the `\V` number if there is one, else the speed argument with its `\T`
//!   (what [`rewrite`](NcDialect::rewrite) replaces); `target_span` = the inline target, or the
//!   declaration's value (the array element); `statement` = instruction to `;`.
//! - Work objects: `\WObj:=name` -> `FrameId::Name` (the declaration's spelling); none or
//!   `wobj0` -> `FrameId::Base`. Every wobjdata declared at module level with a value is a
//!   `FrameDefinition` with pose uframe * oframe. Supported: robhold FALSE (fixed work object,
//!   robot-held tool), ufprog TRUE; ufprog FALSE (moving user frame) is read with its programmed
//!   uframe and a warning; robhold TRUE (robot-held work object) is an error. A wobj not declared
//!   in the files is a named frame (the controller's).
//! - Tools: `Motion::tool` = `FrameId::Name(tool)`; tooldata declared in the files with
//!   robhold TRUE are listed in [`RapidProgram::tools`] (tframe = the TCP on the flange);
//!   stationary tools (robhold FALSE) are errors. The zonedata is kept verbatim, not read.
//!
//! Errors (all collected, at most [`MAX_ERRORS`], each file:line:col with the line): syntax
//! errors; motions or calls of moving PROCs inside IF/FOR/WHILE/TEST (the motion model is a
//! straight sequence); GOTO in routines that move; targets as function calls (`Offs`,
//! `RelTool`, `CRobT`); unknown targets or speeddata; data used by motions that are changed by
//! assignments; multi-dimensional arrays; calls with parameters into PROCs that move;
//! `SearchL` & co. (unsupported motions); `PDispOn`/`PDispSet`/`EOffsOn`/`EOffsSet`.
//! Warnings: `VelSet`, conditional RETURN/EXIT, late-bound calls, motions in error handlers
//! (ignored), moving user frames, external axes, non-unit quaternions.
//!
//! No controller settings are needed: RAPID fixes its units (mm, degrees, mm/s, s), so
//! [`NcOptions`] is not consulted.
//!
//! # Writing
//! [`Rapid::rewrite`] edits the original text only where an edit applies (rules in module
//! `write`): feed edits declare new speeddata (`vRm1`, `vRm2`, ...) and never edit a shared
//! declaration; splits insert `MoveL`s with inline robtargets; a new placement goes into the
//! wobjdata's uframe (or transforms the targets in wobj0); paging (module `paging`) moves long
//! PROC bodies into new modules `Name_1`, ... with PROCs `main_1`, ... called from the original
//! PROC. The writer reads the files again quickly (declarations and routine extents only) and
//! re-parses just the statements it edits, at the spans the program carries; a program whose
//! spans do not match its files is an error.
//!
//! # Limits
//! At most [`MAX_ERRORS`] errors and [`MAX_WARNINGS`] warnings, [`MAX_MOTIONS`] motions, files
//! below 4 GiB; statements, blocks and calls are bounded (no recursion on input nesting).

pub(crate) mod lex;
mod paging;
mod read;
mod walk;
mod write;

#[cfg(test)]
mod tests;

use super::{DialectKind, FrameId, NcDialect, NcOptions, NcProgram, ProgramEdits, SourceFile, SourceSpan};
use crate::diagnostics::Diagnostics;
use nalgebra::Isometry3;

pub use read::{MAX_ERRORS, MAX_WARNINGS};
pub use walk::{MAX_CALL_DEPTH, MAX_MOTIONS, NON_CALL_WORDS, PREDEFINED_SPEEDS};

/// ABB RAPID as an [`NcDialect`].
#[derive(Debug, Clone, Copy, Default)]
pub struct Rapid;

/// A tool declared in the program (`PERS tooldata name := [TRUE, tframe, tload];`).
#[derive(Debug, Clone, PartialEq)]
pub struct ToolDefinition {
    /// The tool, as motions refer to it (`Motion::tool`).
    pub id: FrameId,
    /// The TCP frame on the flange (tframe) [m].
    pub tframe: Isometry3<f64>,
    /// The declaration.
    pub span: SourceSpan,
}

/// A RAPID program: the common motion model plus what only RAPID has.
#[derive(Debug, Clone, PartialEq)]
pub struct RapidProgram {
    /// The motion model.
    pub program: NcProgram,
    /// Robot-held tools declared in the files.
    pub tools: Vec<ToolDefinition>,
}

/// Read RAPID modules (see the module documentation). All errors come back together.
pub fn parse_rapid(files: Vec<SourceFile>) -> Result<RapidProgram, Diagnostics> {
    let mut diags = read::Diags::default();
    let model = read::parse_files(&files, &mut diags);
    let walked = if diags.full() { walk::Walked::default() } else { walk::walk(&model, &files, &mut diags) };
    if !diags.errors.is_empty() {
        return Err(Diagnostics(diags.errors));
    }
    diags.finish_warnings();
    let mut tools = Vec::new();
    for d in &model.decls {
        if let (read::Value::Tool(t), None) = (&d.value, d.routine) {
            if t.robhold {
                let text = files.get(d.file).map_or("", |f| f.text.as_str());
                tools.push(ToolDefinition {
                    id: FrameId::Name(d.name.text(text).to_owned()),
                    tframe: walk::iso(&t.tframe),
                    span: SourceSpan { file: d.file, start: d.stmt.s(), end: d.stmt.e(), line: d.line as usize },
                });
            }
        }
    }
    Ok(RapidProgram {
        program: NcProgram {
            dialect: DialectKind::Rapid,
            files,
            motions: walked.motions,
            frames: walked.frames,
            warnings: diags.warnings,
            encoding: Default::default(),
        },
        tools,
    })
}

impl NcDialect for Rapid {
    fn kind(&self) -> DialectKind {
        DialectKind::Rapid
    }

    fn parse(&self, files: Vec<SourceFile>, _options: &NcOptions) -> Result<NcProgram, Diagnostics> {
        parse_rapid(files).map(|p| p.program)
    }

    /// Write the program with `edits` applied (see module `write` for the exact rules).
    fn rewrite(&self, program: &NcProgram, edits: &ProgramEdits, _options: &NcOptions) -> Result<Vec<SourceFile>, Diagnostics> {
        write::rewrite(program, edits)
    }
}

/// Fuzzing entry: parse the bytes (lossy UTF-8) and, when they parse, check that a rewrite
/// without edits gives them back unchanged (panics otherwise: that is the finding).
pub fn fuzz_parse(data: &[u8]) {
    let text = String::from_utf8_lossy(data).into_owned();
    let files = vec![SourceFile { name: "fuzz.mod".into(), path: None, text }];
    if let Ok(p) = Rapid.parse(files, &NcOptions::default()) {
        match Rapid.rewrite(&p, &ProgramEdits::default(), &NcOptions::default()) {
            Ok(out) => assert_eq!(out, p.files, "rewrite without edits must return the input"),
            Err(e) => panic!("rewrite without edits failed: {e}"),
        }
    }
}
