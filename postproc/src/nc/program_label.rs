//! What a rewritten program says about itself: a header comment in the dialect's own comment
//! syntax (the robomach version, what was changed, the predicted maximum deviation where a
//! simulation gives it) and an optional new program name or number.
//!
//! [`label_program`] runs after the dialect's writer, on the files it returned. Every file
//! that differs from the file it was read from (or is new, e.g. a page) gets the header; a
//! file the edit leaves as it was gets none, so a rewrite that changes nothing changes no
//! byte. A header robomach wrote before (comment lines starting with `robomach`) is replaced,
//! not stacked.
//!
//! | dialect | header lines | where | new name |
//! | --- | --- | --- | --- |
//! | G-code | `(robomach ...)` | after the `O` number (else after `%`, else first) | the `O` number (digits), added after `%` if missing |
//! | APT CLDATA | `$$ robomach ...` | first lines | `PARTNO / NAME` (added if missing) |
//! | INFORM | `'robomach ...` (at most 32 characters each) | after `NOP` | `//NAME`, file `NAME.JBI` |
//! | KRL | `; robomach ...` | after `DEF` / `DEFDAT` | `DEF NAME(`, `DEFDAT NAME`, files `NAME.src` / `NAME.dat` |
//! | RAPID | `! robomach ...` | after `MODULE` | `MODULE Name`, file `Name.<ext>` |
//! | Fanuc LS | `! robomach ... ;` statements (at most 32 characters each) | first lines of `/MN`, statements renumbered, `LINE_COUNT` updated | `/PROG NAME`, file `NAME.LS` |
//!
//! Only the main file is renamed; pages keep the names the writer gave them (a new name equal
//! to another output file's name is an error).

use super::{DialectKind, SourceFile};
use crate::nc::text_edit::line_end_of;
use std::path::Path;

/// What a rewritten program's header says, and its new name.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ProgramLabel {
    /// What was changed, one short phrase each (e.g. `feeds x0.9 on 120 cutting motions`).
    pub changes: Vec<String>,
    /// Predicted maximum deviation [m], where a simulation of the rewritten program gives it;
    /// `None`: the header says that it was not predicted.
    pub max_deviation: Option<f64>,
    /// Points the predicted maximum leaves out (unreachable or out of the joint limits): said
    /// beside it, since the maximum does not cover them.
    pub left_out: usize,
    /// What the maximum is of, said in parentheses after it (e.g. `period-mean |d|`).
    pub deviation_basis: String,
    /// New program name (INFORM, KRL, RAPID, Fanuc, APT) or number (G-code `O` number).
    pub program_name: Option<String>,
}

/// Longest INFORM `'` and Fanuc `!` comment text the pendants show.
const SHORT_COMMENT: usize = 32;

impl ProgramLabel {
    /// The header's text lines (without comment syntax); each starts with `robomach`.
    pub fn header_lines(&self) -> Vec<String> {
        let mut out = vec![format!("robomach {} rewrite", env!("CARGO_PKG_VERSION"))];
        for c in &self.changes {
            out.push(format!("robomach changed: {c}"));
        }
        let basis = if self.deviation_basis.is_empty() { String::new() } else { format!(" ({})", self.deviation_basis) };
        out.push(match self.max_deviation {
            Some(d) if self.left_out > 0 => format!(
                "robomach predicted max deviation: {:.3} mm{basis}, {} unreachable or out-of-limit points left out",
                d * 1e3,
                self.left_out
            ),
            Some(d) => format!("robomach predicted max deviation: {:.3} mm{basis}", d * 1e3),
            None => "robomach predicted max deviation: not computed".to_string(),
        });
        out
    }

    /// How many lines the header takes in a file of dialect `kind`.
    pub fn header_line_count(&self, kind: DialectKind) -> usize {
        let lines = self.header_lines();
        match kind {
            DialectKind::Inform | DialectKind::FanucLs => short_lines(&lines).len(),
            _ => lines.len(),
        }
    }

    /// Make room for the header on every page: a page limit of `edits` is lowered by the
    /// header's lines, so that a labelled page still has at most the lines asked for. Error
    /// when the limit leaves no room for the program's own lines.
    pub fn make_room(&self, kind: DialectKind, edits: &mut super::ProgramEdits) -> Result<(), String> {
        let Some(n) = edits.max_lines_per_file else { return Ok(()) };
        let header = self.header_line_count(kind);
        if n <= header + 1 {
            return Err(format!(
                "--max-lines-per-page {n}: the header comment takes {header} lines of each page: expected more than {}",
                header + 1
            ));
        }
        edits.max_lines_per_file = Some(n - header);
        Ok(())
    }

    /// Check the new name against the dialect's rules; errors say what is expected.
    pub fn check_name(&self, kind: DialectKind) -> Result<(), String> {
        let Some(n) = &self.program_name else { return Ok(()) };
        let ident = |max: usize, extra: &[char]| {
            n.len() <= max
                && n.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_')
                && n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || extra.contains(&c))
        };
        let (ok, expected) = match kind {
            DialectKind::Gcode => {
                let digits = n.strip_prefix(['O', 'o']).unwrap_or(n);
                (
                    !digits.is_empty()
                        && digits.len() <= 8
                        && digits.chars().all(|c| c.is_ascii_digit())
                        && digits.parse::<u32>().is_ok_and(|v| v > 0),
                    "a program number of 1 to 8 digits (e.g. 1234 or O1234)",
                )
            }
            DialectKind::Inform => (ident(32, &['-']), "a job name of at most 32 letters, digits, _ or -"),
            DialectKind::Krl => (ident(24, &[]), "a KRL name of at most 24 letters, digits or _, not starting with a digit"),
            DialectKind::Rapid => (ident(32, &[]), "a RAPID name of at most 32 letters, digits or _, starting with a letter"),
            DialectKind::FanucLs => (
                ident(36, &[]) && !n.chars().any(|c| c.is_ascii_lowercase()),
                "a Fanuc program name of at most 36 upper-case letters, digits or _, starting with a letter",
            ),
            DialectKind::AptCldata => (
                !n.is_empty() && n.len() <= 66 && n.chars().all(|c| c.is_ascii_graphic() || c == ' '),
                "a PARTNO text of at most 66 printable characters",
            ),
        };
        if ok { Ok(()) } else { Err(format!("--program-name \"{n}\": expected {expected}")) }
    }
}

/// Whether `f` is one of the program's files as read (same path, else same name, same text).
fn is_original(originals: &[SourceFile], f: &SourceFile) -> bool {
    originals.iter().any(|o| match (&o.path, &f.path) {
        (Some(a), Some(b)) => a == b && o.text == f.text,
        _ => o.name == f.name && o.text == f.text,
    })
}

/// Whether `f` is a text file for the operator that a writer adds beside the program (INFORM
/// `UFRAME<n>.txt`, the frame data of a new placement to teach): no program, no header.
fn is_operator_note(f: &SourceFile) -> bool {
    Path::new(&f.name).extension().is_some_and(|e| e.eq_ignore_ascii_case("txt"))
}

/// Label the rewritten files of a program read from `originals` ([`ProgramLabel`], module
/// documentation). Errors: a name the dialect does not accept, a program without the place
/// the dialect's header or name goes, a new name taken by another output file.
pub fn label_program(
    kind: DialectKind,
    originals: &[SourceFile],
    mut files: Vec<SourceFile>,
    label: &ProgramLabel,
) -> Result<Vec<SourceFile>, String> {
    label.check_name(kind)?;
    if let Some(name) = &label.program_name {
        rename(kind, &mut files, name)?;
    }
    let lines = label.header_lines();
    for f in &mut files {
        if is_original(originals, f) || is_operator_note(f) {
            continue;
        }
        let text = std::mem::take(&mut f.text);
        let labelled = match kind {
            DialectKind::Gcode => gcode_header(text, &lines),
            DialectKind::AptCldata => Ok(insert_after(text, None, &lines, |l| format!("$$ {l}"), |t| t.starts_with("$$"))),
            DialectKind::Inform => inform_header(text, &lines),
            DialectKind::Krl => krl_header(text, &lines),
            DialectKind::Rapid => rapid_header(text, &lines),
            DialectKind::FanucLs => fanuc_header(&text, &lines),
        };
        f.text = labelled.map_err(|e| format!("{}: {e}", f.name))?;
    }
    Ok(files)
}

/// Lines of `text` with their line ends (`split_inclusive`).
fn lines_of(text: &str) -> std::str::SplitInclusive<'_, char> {
    text.split_inclusive('\n')
}

/// The comment text of a header line of ours in any dialect's syntax, if `line` is one.
fn is_ours(comment_body: &str) -> bool {
    comment_body.trim_start().starts_with("robomach")
}

/// Byte offset of the start of line `k` (0-based; the text's length past the end).
fn line_start(text: &str, k: usize) -> usize {
    lines_of(text).take(k).map(str::len).sum()
}

/// `text` with `lines` (each formatted by `fmt`) inserted after line `after` (0-based; `None`:
/// at the top), replacing the lines of an earlier header there (`comment` tells comment lines
/// by their trimmed text). Edits the text in place: a program of 100 MB is not copied.
fn insert_after(
    mut text: String,
    after: Option<usize>,
    lines: &[String],
    fmt: impl Fn(&str) -> String,
    comment: impl Fn(&str) -> bool,
) -> String {
    let eol = line_end_of(&text);
    let mut at = after.map_or(0, |a| line_start(&text, a + 1));
    let mut end = at;
    for l in lines_of(&text[at..]) {
        let t = l.trim();
        if comment(t) && is_ours(strip_comment_syntax(t)) {
            end += l.len();
        } else {
            break;
        }
    }
    let mut header = String::with_capacity(lines.len() * 48);
    if at > 0 && at == text.len() && !text.ends_with('\n') {
        header.push_str(eol);
    }
    for l in lines {
        header.push_str(&fmt(l));
        header.push_str(eol);
    }
    at = at.min(text.len());
    text.replace_range(at..end.max(at), &header);
    text
}

/// The text of a comment line without the comment syntax of any dialect.
fn strip_comment_syntax(t: &str) -> &str {
    let t = t.trim();
    let t = t.strip_prefix("$$").or_else(|| t.strip_prefix(['(', '\'', ';', '!'])).unwrap_or(t);
    t.trim_end_matches([')', ';']).trim()
}

/// Wrap each header line at `SHORT_COMMENT` characters (continuations start with `robomach`).
fn short_lines(lines: &[String]) -> Vec<String> {
    let mut out = Vec::new();
    for l in lines {
        let mut cur = String::new();
        for w in l.split(' ') {
            if !cur.is_empty() && cur.len() + 1 + w.len() > SHORT_COMMENT {
                out.push(std::mem::take(&mut cur));
                cur.push_str("robomach");
            }
            if !cur.is_empty() {
                cur.push(' ');
            }
            cur.push_str(w);
        }
        out.push(cur);
    }
    out
}

/// Index of the first line whose trimmed text satisfies `p`.
fn find_line(text: &str, p: impl Fn(&str) -> bool) -> Option<usize> {
    lines_of(text).position(|l| p(l.trim()))
}

fn starts_ic(t: &str, word: &str) -> bool {
    t.len() >= word.len() && t.as_bytes()[..word.len()].eq_ignore_ascii_case(word.as_bytes())
}

/// The line of the program number `O<n>` near the top (before the first block), if any.
fn gcode_o_line(text: &str) -> Option<usize> {
    for (i, l) in lines_of(text).enumerate() {
        let t = l.trim().trim_start_matches('\u{feff}');
        if t.is_empty() || t == "%" || t.starts_with('(') || t.starts_with(';') {
            continue;
        }
        let b = t.as_bytes();
        return (b.len() > 1 && b[0].eq_ignore_ascii_case(&b'O') && b[1].is_ascii_digit()).then_some(i);
    }
    None
}

fn gcode_header(text: String, lines: &[String]) -> Result<String, String> {
    let after = gcode_o_line(&text).or_else(|| find_line(&text, |t| t.trim_start_matches('\u{feff}') == "%"));
    // a comment may hold no parenthesis
    let fmt = |l: &str| format!("({})", l.replace('(', "[").replace(')', "]"));
    Ok(insert_after(text, after, lines, fmt, |t| t.starts_with('(')))
}

fn inform_header(text: String, lines: &[String]) -> Result<String, String> {
    let nop = find_line(&text, |t| t == "NOP").ok_or("expected a NOP line in //INST (the header comment goes after it)")?;
    Ok(insert_after(text, Some(nop), &short_lines(lines), |l| format!("'{l}"), |t| t.starts_with('\'')))
}

fn krl_header(text: String, lines: &[String]) -> Result<String, String> {
    let def = find_line(&text, |t| {
        let t = t.strip_prefix("GLOBAL ").map_or(t, str::trim_start);
        starts_ic(t, "DEF ") || starts_ic(t, "DEFDAT ") || starts_ic(t, "DEFFCT ")
    })
    .ok_or("expected a DEF or DEFDAT line (the header comment goes after it)")?;
    Ok(insert_after(text, Some(def), lines, |l| format!("; {l}"), |t| t.starts_with(';')))
}

fn rapid_header(text: String, lines: &[String]) -> Result<String, String> {
    let module =
        find_line(&text, |t| starts_ic(t, "MODULE ")).ok_or("expected a MODULE line (the header comment goes after it)")?;
    let indent: String = lines_of(&text)
        .nth(module + 1)
        .map(|l| l.chars().take_while(|c| *c == ' ' || *c == '\t').collect())
        .filter(|s: &String| !s.is_empty())
        .unwrap_or_else(|| "  ".into());
    Ok(insert_after(text, Some(module), lines, |l| format!("{indent}! {l}"), |t| t.starts_with('!')))
}

/// The `n:` number at the start of a Fanuc /MN line: (byte range of the digits).
fn fanuc_number(line: &str) -> Option<(usize, usize)> {
    let start = line.len() - line.trim_start().len();
    let digits = line[start..].bytes().take_while(u8::is_ascii_digit).count();
    (digits > 0 && line[start + digits..].starts_with(':')).then_some((start, start + digits))
}

/// Whether the Fanuc statement line `l` (number at `e`) is a header comment of ours.
fn fanuc_ours(l: &str, e: usize) -> bool {
    is_ours(l[e + 1..].trim().trim_start_matches('!').trim_end_matches(';'))
}

/// The header as the first statements of `/MN`, the statements after it renumbered and
/// `LINE_COUNT` set to their count (one pass, no line kept apart).
fn fanuc_header(text: &str, lines: &[String]) -> Result<String, String> {
    let mn = find_line(text, |t| t == "/MN").ok_or("expected a /MN section (the header comment goes first in it)")?;
    let short = short_lines(lines);
    let eol = line_end_of(text);
    // statements of /MN, not counting an earlier header of ours (its first statements)
    let mut count = 0usize;
    let mut leading = true;
    for l in lines_of(text).skip(mn + 1).take_while(|l| !l.trim_start().starts_with('/')) {
        if let Some((_, e)) = fanuc_number(l) {
            leading = leading && fanuc_ours(l, e);
            count += usize::from(!leading);
        }
    }
    let total = short.len() + count;
    let mut out = String::with_capacity(text.len() + short.len() * 48);
    let mut section_end = false;
    let mut n = short.len();
    let mut header_done = false;
    for (k, l) in lines_of(text).enumerate() {
        if k < mn {
            let t = l.trim_start();
            if starts_ic(t, "LINE_COUNT") {
                let indent = &l[..l.len() - t.len()];
                let key_end = t.find('=').map_or(t.len(), |i| i + 1);
                let line_end = if l.ends_with("\r\n") {
                    "\r\n"
                } else if l.ends_with('\n') {
                    "\n"
                } else {
                    ""
                };
                out.push_str(indent);
                out.push_str(&t[..key_end]);
                out.push_str(&format!(" {total};{line_end}"));
            } else {
                out.push_str(l);
            }
            continue;
        }
        if k == mn {
            out.push_str(l);
            for (j, h) in short.iter().enumerate() {
                out.push_str(&format!("{:4}:  !{h} ;{eol}", j + 1));
            }
            continue;
        }
        if section_end || l.trim_start().starts_with('/') {
            section_end = true;
            out.push_str(l);
            continue;
        }
        match fanuc_number(l) {
            Some((_, e)) if !header_done && fanuc_ours(l, e) => {} // the earlier header
            Some((s, e)) => {
                header_done = true;
                n += 1;
                // right-aligned in the field of the old number and its indent (`%4d:`), so
                // that the colons stay in one column past 9, 99, ...
                if l[..s].bytes().all(|b| b == b' ') {
                    out.push_str(&format!("{n:>e$}"));
                } else {
                    out.push_str(&l[..s]);
                    out.push_str(&n.to_string());
                }
                out.push_str(&l[e..]);
            }
            None => out.push_str(l),
        }
    }
    Ok(out)
}

/// The file name of `f` with its stem replaced by `stem` (extension kept).
fn renamed(f: &mut SourceFile, stem: &str) {
    let ext = Path::new(&f.name).extension().map(|e| e.to_string_lossy().into_owned());
    let file = match ext {
        Some(e) => format!("{stem}.{e}"),
        None => stem.to_string(),
    };
    let name_path = Path::new(&f.name);
    f.name = match name_path.parent().filter(|p| !p.as_os_str().is_empty()) {
        Some(p) => p.join(&file).display().to_string(),
        None => file.clone(),
    };
    if let Some(p) = &mut f.path {
        p.set_file_name(&file);
    }
}

fn stem_of(f: &SourceFile) -> String {
    Path::new(&f.name).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()
}

/// Replace the first word after `keyword` on the first line that starts with it.
fn replace_word_after(text: &str, keyword: &str, new: &str, word_end: impl Fn(char) -> bool) -> Option<String> {
    let mut offset = 0;
    for l in text.split_inclusive('\n') {
        let t = l.trim_start();
        if starts_ic(t, keyword) {
            let lead = l.len() - t.len();
            let rest = &t[keyword.len()..];
            let ws = rest.len() - rest.trim_start().len();
            let start = offset + lead + keyword.len() + ws;
            let len = text[start..].find(|c: char| word_end(c)).unwrap_or(text.len() - start);
            return Some(format!("{}{new}{}", &text[..start], &text[start + len..]));
        }
        offset += l.len();
    }
    None
}

/// Give the main program (`files[0]`, with its `.dat` for KRL) the name `name`.
fn rename(kind: DialectKind, files: &mut [SourceFile], name: &str) -> Result<(), String> {
    let Some(main) = files.first() else { return Ok(()) };
    let main_name = main.name.clone();
    let not_found = |what: &str| format!("{main_name}: expected {what} to rename the program");
    let ident_end = |c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == '$');
    match kind {
        DialectKind::Gcode => {
            let digits = name.strip_prefix(['O', 'o']).unwrap_or(name);
            let text = std::mem::take(&mut files[0].text);
            files[0].text = match gcode_o_line(&text) {
                Some(_) => {
                    replace_word_after(&text, "O", digits, |c| !c.is_ascii_digit()).ok_or_else(|| not_found("an O number"))?
                }
                None => {
                    let after = find_line(&text, |t| t.trim_start_matches('\u{feff}') == "%");
                    insert_after(text, after, &[format!("O{digits}")], |l| l.to_string(), |_| false)
                }
            };
        }
        DialectKind::AptCldata => {
            let mut text = std::mem::take(&mut files[0].text);
            files[0].text = match find_line(&text, |t| starts_ic(t, "PARTNO")) {
                // the whole rest of the line is the part name
                Some(i) => {
                    let (a, b) = (line_start(&text, i), line_start(&text, i + 1));
                    let l = &text[a..b];
                    let eol = if l.ends_with("\r\n") {
                        "\r\n"
                    } else if l.ends_with('\n') {
                        "\n"
                    } else {
                        ""
                    };
                    text.replace_range(a..b, &format!("PARTNO / {name}{eol}"));
                    text
                }
                None => {
                    let after = lines_of(&text).take_while(|l| l.trim().starts_with("$$")).count().checked_sub(1);
                    insert_after(text, after, &[format!("PARTNO / {name}")], |l| l.to_string(), |_| false)
                }
            };
        }
        DialectKind::Inform => {
            let t = replace_word_after(&files[0].text, "//NAME", name, char::is_whitespace)
                .ok_or_else(|| not_found("a //NAME line"))?;
            files[0].text = t;
            renamed(&mut files[0], name);
        }
        DialectKind::Rapid => {
            let t = replace_word_after(&files[0].text, "MODULE", name, ident_end).ok_or_else(|| not_found("a MODULE line"))?;
            files[0].text = t;
            renamed(&mut files[0], name);
        }
        DialectKind::FanucLs => {
            let t = replace_word_after(&files[0].text, "/PROG", name, ident_end).ok_or_else(|| not_found("a /PROG line"))?;
            files[0].text = t;
            renamed(&mut files[0], name);
        }
        DialectKind::Krl => {
            let old = stem_of(&files[0]);
            let t = replace_word_after(&files[0].text, "DEF ", name, ident_end)
                .or_else(|| replace_word_after(&files[0].text, "GLOBAL DEF ", name, ident_end))
                .ok_or_else(|| not_found("a DEF line"))?;
            files[0].text = t;
            renamed(&mut files[0], name);
            // its data list
            if let Some(d) = files.iter_mut().skip(1).find(|f| {
                stem_of(f).eq_ignore_ascii_case(&old)
                    && Path::new(&f.name).extension().is_some_and(|e| e.eq_ignore_ascii_case("dat"))
            }) {
                let t = replace_word_after(&d.text, "DEFDAT ", name, ident_end)
                    .ok_or_else(|| format!("{}: expected a DEFDAT line to rename the program", d.name))?;
                d.text = t;
                renamed(d, name);
            }
        }
    }
    // no two output files of one name
    let file_name = |f: &SourceFile| Path::new(&f.name).file_name().map(|n| n.to_string_lossy().to_ascii_lowercase());
    for (i, a) in files.iter().enumerate() {
        if files[..i].iter().any(|b| file_name(a) == file_name(b)) {
            return Err(format!(
                "--program-name {name}: the rewritten program already has a file {}: expected another name",
                a.name
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn file(name: &str, text: &str) -> SourceFile {
        SourceFile { name: name.into(), path: None, text: text.into() }
    }

    fn label(name: Option<&str>) -> ProgramLabel {
        ProgramLabel {
            changes: vec!["feeds x0.9 on 2 cutting motions".into()],
            max_deviation: Some(0.0123e-3),
            left_out: 0,
            deviation_basis: String::new(),
            program_name: name.map(str::to_string),
        }
    }

    #[test]
    fn pages_keep_room_for_the_header() {
        let l = label(None);
        let mut e = crate::nc::ProgramEdits { max_lines_per_file: Some(40), ..Default::default() };
        l.make_room(DialectKind::Inform, &mut e).unwrap();
        assert_eq!(e.max_lines_per_file, Some(40 - short_lines(&l.header_lines()).len()));
        let mut e = crate::nc::ProgramEdits { max_lines_per_file: Some(3), ..Default::default() };
        assert!(l.make_room(DialectKind::Gcode, &mut e).unwrap_err().contains("header"));
    }

    #[test]
    fn short_comments_wrap_at_32_characters_and_keep_the_marker() {
        let l = short_lines(&["robomach changed: feeds x0.9 on 120 cutting motions of the program".into()]);
        assert!(l.len() > 1 && l.iter().all(|s| s.len() <= SHORT_COMMENT && s.starts_with("robomach")), "{l:?}");
    }

    #[test]
    fn an_unchanged_file_gets_no_header() {
        let f = vec![file("a.nc", "%\nO1\nG1 X1 F100\nM30\n%\n")];
        let out = label_program(DialectKind::Gcode, &f, f.clone(), &label(None)).unwrap();
        assert_eq!(out, f);
    }

    #[test]
    fn a_second_label_replaces_the_first() {
        let orig = vec![file("a.nc", "%\nO1 (PART)\nG1 X1 F100\nM30\n%\n")];
        let mut changed = orig.clone();
        changed[0].text = changed[0].text.replace("F100", "F90");
        let once = label_program(DialectKind::Gcode, &orig, changed, &label(None)).unwrap();
        assert!(once[0].text.starts_with("%\nO1 (PART)\n(robomach "), "{}", once[0].text);
        assert!(once[0].text.contains("(robomach predicted max deviation: 0.012 mm)\nG1 X1 F90\n"), "{}", once[0].text);
        let mut again = once.clone();
        again[0].text = again[0].text.replace("F90", "F80");
        let twice = label_program(DialectKind::Gcode, &once, again, &label(None)).unwrap();
        assert_eq!(twice[0].text.matches("robomach").count(), once[0].text.matches("robomach").count());
    }

    #[test]
    fn fanuc_statements_are_renumbered_and_counted() {
        let t = "/PROG  A\n/ATTR\nLINE_COUNT\t= 2;\n/MN\n   1:  UFRAME_NUM=1 ;\n   2:L P[1] 10mm/sec FINE    ;\n/POS\n/END\n";
        let orig = vec![file("A.LS", t)];
        let mut changed = orig.clone();
        changed[0].text = t.replace("10mm", "9mm");
        let out = label_program(DialectKind::FanucLs, &orig, changed, &label(Some("B"))).unwrap();
        let o = &out[0];
        assert_eq!(o.name, "B.LS");
        assert!(o.text.starts_with("/PROG  B\n"), "{}", o.text);
        let numbers: Vec<usize> = o.text.lines().filter_map(|l| fanuc_number(l).map(|(s, e)| l[s..e].parse().unwrap())).collect();
        assert_eq!(numbers, (1..=numbers.len()).collect::<Vec<_>>());
        assert!(o.text.contains(&format!("LINE_COUNT\t= {};", numbers.len())), "{}", o.text);
        assert!(o.text.contains(":L P[1] 9mm/sec FINE"), "{}", o.text);
        // past 9 statements the numbers keep the `%4d:` field: the colons stay in one column
        let body: String = (1..=12).map(|k| format!("{k:4}:L P[{k}] 10mm/sec FINE    ;\n")).collect();
        let t = format!("/PROG  A\n/ATTR\nLINE_COUNT\t= 12;\n/MN\n{body}/POS\n/END\n");
        let mut changed = vec![file("A.LS", &t)];
        changed[0].text = t.replace("P[1] 10mm", "P[1] 9mm");
        let out = label_program(DialectKind::FanucLs, &[file("A.LS", &t)], changed, &label(None)).unwrap();
        let columns: std::collections::BTreeSet<usize> =
            out[0].text.lines().filter_map(|l| fanuc_number(l).map(|(_, e)| e)).collect();
        assert_eq!(columns.len(), 1, "{}", out[0].text);
        assert!(out[0].text.lines().filter_map(fanuc_number).count() > 12);
    }

    #[test]
    fn names_follow_each_dialects_rules() {
        let bad = [
            (DialectKind::Gcode, "12a"),
            (DialectKind::Gcode, "0"),
            (DialectKind::Krl, "1ABC"),
            (DialectKind::Rapid, "a-b"),
            (DialectKind::FanucLs, "lower"),
            (DialectKind::Inform, "A B"),
        ];
        for (k, n) in bad {
            assert!(label(Some(n)).check_name(k).unwrap_err().contains("expected"), "{k:?} {n}");
        }
        for (k, n) in [(DialectKind::Gcode, "O1234"), (DialectKind::Krl, "FACE_2"), (DialectKind::Rapid, "Face2")] {
            assert!(label(Some(n)).check_name(k).is_ok(), "{k:?} {n}");
        }
    }
}
