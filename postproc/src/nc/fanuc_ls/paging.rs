//! Paging: a program longer than `max_lines_per_file` becomes programs `NAME_1`, `NAME_2`, ...
//! called from the main program (see the module documentation of [`super`]).

use super::read::{Diags, LsFile, Numbering, Stmt, analyse, p_refs};
use super::write::number_field;
use crate::diagnostics::Diagnostics;
use crate::nc::SourceFile;
use std::collections::HashSet;

pub(crate) fn page(files: Vec<SourceFile>, max: usize) -> Result<Vec<SourceFile>, Diagnostics> {
    let a = analyse(&files);
    if !a.errors.is_empty() {
        return Err(Diagnostics(a.errors));
    }
    let mut d = Diags::default();
    if max < 3 {
        d.general_error(
            files.first().map_or("", |f| f.name.as_str()),
            format!("max_lines_per_file = {max}: expected at least 3"),
        );
        return Err(Diagnostics(d.finish().0));
    }
    let names: HashSet<String> = a.ls.iter().zip(&files).map(|(f, sf)| f.name_upper(&sf.text)).collect();
    let mut out = Vec::with_capacity(files.len());
    for (fi, sf) in files.iter().enumerate() {
        let f = &a.ls[fi];
        if f.lines.len() <= max {
            out.push(sf.clone());
            continue;
        }
        match page_file(sf, f, max, &names) {
            Ok(pages) => out.extend(pages),
            Err((at, msg)) => match at {
                Some(at) => d.error(&sf.name, &sf.text, at, msg),
                None => d.general_error(&sf.name, msg),
            },
        }
    }
    if d.errors.is_empty() { Ok(out) } else { Err(Diagnostics(d.finish().0)) }
}

fn page_file(
    sf: &SourceFile,
    f: &LsFile,
    max: usize,
    names: &HashSet<String>,
) -> Result<Vec<SourceFile>, (Option<usize>, String)> {
    let text = &sf.text;
    let b = text.as_bytes();
    let le = f.line_end;
    for (i, l) in f.lines.iter().enumerate() {
        match l.stmt {
            Stmt::Flow | Stmt::Label => {
                return Err((Some(l.start), "a program with jumps or labels cannot be split into pages".into()));
            }
            Stmt::End if i + 1 != f.lines.len() => {
                return Err((Some(l.start), "END before the last statement: the program cannot be split into pages".into()));
            }
            _ => {}
        }
    }
    if f.numbering == Numbering::Irregular {
        return Err((
            f.lines.first().map(|l| l.start),
            "the statement numbers are not 1, 2, 3, ...: the program cannot be split into pages".into(),
        ));
    }
    let name = &text[f.prog_name.0..f.prog_name.1];
    let prog_rest = &text[f.prog_name.1..f.prog_line.1];
    let (mn_start, mn_next) = f.mn_line.ok_or_else(|| (None, "no /MN section".to_string()))?;
    let header = |count: usize| -> String {
        // /ATTR and /APPL as written, LINE_COUNT set.
        let (hs, he) = (f.prog_line.1, mn_start);
        match f.line_count {
            Some((s, e)) if s >= hs && e <= he => format!("{}{count}{}", &text[hs..s], &text[e..he]),
            _ => text[hs..he].to_owned(),
        }
    };
    let mn_header = &text[mn_start..mn_next];
    let pos_header = f.pos_line.map_or(format!("/POS{le}"), |(s, e)| text[s..e].to_owned());
    let end_part = f.end_line.map_or(format!("/END{le}"), |(s, _)| text[s..].to_owned());
    // Split statements into pages.
    let mut pages: Vec<(Vec<String>, std::ops::Range<usize>)> = Vec::new();
    let mut uframe: Option<String> = None;
    let mut utool: Option<String> = None;
    let mut i = 0;
    while i < f.lines.len() {
        let restate: Vec<String> =
            if pages.is_empty() { Vec::new() } else { uframe.iter().chain(utool.iter()).cloned().collect() };
        let room = max - restate.len();
        let j = (i + room).min(f.lines.len());
        for l in &f.lines[i..j] {
            let body = text[l.colon + 1..=l.semicolon].to_owned();
            match l.stmt {
                Stmt::UframeNum(_) => uframe = Some(body),
                Stmt::UtoolNum(_) => utool = Some(body),
                _ => {}
            }
        }
        pages.push((restate, i..j));
        i = j;
    }
    let count = pages.len();
    if count > max {
        return Err((
            None,
            format!("{count} pages need {count} CALL lines in the main program, more than {max}: raise max_lines_per_file"),
        ));
    }
    let (dir, ext) = split_file_name(&sf.name);
    let mut out = Vec::with_capacity(count + 1);
    // Main program.
    let mut main = String::with_capacity(1024 + 32 * count);
    main.push_str(&text[..f.prog_line.1]);
    main.push_str(&header(count));
    main.push_str(mn_header);
    let field = f.lines.first().map_or("   1", |l| &text[l.start..l.colon]);
    let mut page_names = Vec::with_capacity(count);
    for k in 1..=count {
        let pname = format!("{name}_{k}");
        if names.contains(&pname.to_ascii_uppercase()) {
            return Err((Some(f.prog_name.0), format!("page name {pname} is already a program of the set")));
        }
        let prefix = if f.numbering == Numbering::Sequential { number_field(field, k) } else { field.to_owned() };
        main.push_str(&format!("{prefix}:  CALL {pname} ;{le}"));
        page_names.push(pname);
    }
    main.push_str(&pos_header);
    main.push_str(&end_part);
    out.push(SourceFile { name: sf.name.clone(), path: sf.path.clone(), text: main });
    for (k, (restate, range)) in pages.iter().enumerate() {
        let pname = &page_names[k];
        let mut s = String::with_capacity(text.len() / count + 1024);
        s.push_str(&text[..f.prog_name.0]);
        s.push_str(pname);
        s.push_str(prog_rest);
        s.push_str(&header(restate.len() + range.len()));
        s.push_str(mn_header);
        let mut n = 0;
        for body in restate {
            n += 1;
            let prefix = if f.numbering == Numbering::Sequential { number_field(field, n) } else { field.to_owned() };
            s.push_str(&format!("{prefix}:{body}{le}"));
        }
        let mut used: HashSet<u32> = HashSet::new();
        for l in &f.lines[range.clone()] {
            n += 1;
            let fld = &text[l.start..l.colon];
            if f.numbering == Numbering::Sequential {
                s.push_str(&number_field(fld, n));
            } else {
                s.push_str(fld);
            }
            s.push_str(&text[l.colon..l.next]);
            if !text[l.colon..l.next].ends_with('\n') {
                s.push_str(le);
            }
            used.extend(p_refs(&b[l.start..l.end]));
        }
        s.push_str(&pos_header);
        for e in &f.entries {
            if used.contains(&e.n) {
                s.push_str(&text[e.start..e.next]);
                if !text[e.start..e.next].ends_with('\n') {
                    s.push_str(le);
                }
            }
        }
        s.push_str(&end_part);
        out.push(SourceFile { name: format!("{dir}{pname}{ext}"), path: None, text: s });
    }
    Ok(out)
}

/// Directory part (with its separator) and extension (with its dot) of a file name.
fn split_file_name(name: &str) -> (&str, &str) {
    let base_start = name.rfind(['/', '\\']).map_or(0, |p| p + 1);
    let base = &name[base_start..];
    let ext = base.rfind('.').map_or("", |p| &base[p..]);
    (&name[..base_start], ext)
}
