//! Paging: a long G-code program becomes Fanuc subprograms `O<k> ... M99`, called by
//! `M98 P<k>` from the main program (see the module documentation of [`super`]).

use super::interpret::{NcMotion, NcSink, interpret_nc};
use super::settings;
use crate::diagnostics::{Diagnostic, Diagnostics};
use crate::nc::text_edit::line_end_of;
use crate::nc::{NcOptions, SourceFile};

struct NullSink;

impl NcSink for NullSink {
    fn motion(&mut self, _m: &NcMotion) {}
}

/// Split the main program into Fanuc subprogram pages of at most `max` lines (module doc).
pub(super) fn page(files: Vec<SourceFile>, max: usize, options: &NcOptions) -> Result<Vec<SourceFile>, Diagnostics> {
    let count = |t: &str| t.split_inclusive('\n').count();
    if files.iter().all(|f| count(&f.text) <= max) {
        return Ok(files);
    }
    let fail =
        |msg: String| Err(Diagnostics(vec![Diagnostic::error(files.first().map_or("?", |f| f.name.as_str()), 0, 0, "", msg)]));
    if files.len() > 1 {
        return fail("the program already has subprogram files: paging it again is not supported".into());
    }
    let (_, summary) = interpret_nc(&files, &settings(options), &mut NullSink)?;
    if summary.calls.iter().any(|&c| c > 0) || summary.numbers.len() > 1 {
        return fail("the program already calls subprograms (M98): paging it again is not supported".into());
    }
    let Some(main) = files.first() else { return Ok(files) };
    let (Some(first), Some(last)) = (summary.first_action, summary.last_action) else {
        return fail(format!("the program has more than {max} lines but no motions to put on pages"));
    };
    let lines: Vec<&str> = main.text.split_inclusive('\n').collect();
    let (a, b) = (first.line_no.saturating_sub(1), last.line_no.min(lines.len()));
    let (header, body, footer) = (&lines[..a.min(b)], &lines[a.min(b)..b], &lines[b..]);
    let eol = line_end_of(&main.text);
    let percent = main.text.trim_start_matches('\u{feff}').trim_start().starts_with('%');
    let overhead = 2 + if percent { 2 } else { 0 };
    if max <= overhead {
        return fail(format!("max_lines_per_file = {max} leaves no room on a page: expected at least {}", overhead + 1));
    }
    let per_page = max - overhead;
    let pages = body.len().div_ceil(per_page);
    let main_lines = header.len() + pages + footer.len();
    if main_lines > max {
        return fail(format!(
            "the main program would have {main_lines} lines ({} before the first motion, {pages} calls, {} after the last): expected max_lines_per_file >= {main_lines}",
            header.len(),
            footer.len()
        ));
    }
    let base = summary.numbers.first().copied().flatten().unwrap_or(1000);
    if u64::from(base) + pages as u64 > 99_999_999 {
        return fail(format!("page numbers above O99999999 (main O{base}, {pages} pages)"));
    }
    let width = if base < 1000 { 4 } else { 0 };
    let ext = match main.name.rfind('.') {
        Some(i) if i > 0 => &main.name[i..],
        _ => ".nc",
    };
    let mut main_text = String::with_capacity(main.text.len() / pages.max(1) + 256);
    header.iter().for_each(|l| main_text.push_str(l));
    let mut out = vec![];
    for (k, chunk) in body.chunks(per_page).enumerate() {
        let number = base + 1 + k as u32;
        main_text.push_str(&format!("M98 P{number:0width$}{eol}"));
        let mut t = String::new();
        if percent {
            t.push('%');
            t.push_str(eol);
        }
        t.push_str(&format!("O{number:0width$} (PAGE {} OF {pages}){eol}", k + 1));
        for l in chunk {
            t.push_str(l);
        }
        if !t.ends_with('\n') {
            t.push_str(eol);
        }
        t.push_str("M99");
        t.push_str(eol);
        if percent {
            t.push('%');
            t.push_str(eol);
        }
        let name = format!("O{number:0width$}{ext}");
        let path = main.path.as_ref().map(|p| p.with_file_name(&name));
        out.push(SourceFile { name, path, text: t });
    }
    footer.iter().for_each(|l| main_text.push_str(l));
    let mut result = vec![SourceFile { name: main.name.clone(), path: main.path.clone(), text: main_text }];
    result.extend(out);
    Ok(result)
}
