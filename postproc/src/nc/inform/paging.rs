//! Paging: a job longer than `max_lines_per_file` becomes sub-jobs `NAME_1`, `NAME_2`, ... called
//! from the main job (see the module documentation of [`super`]).

use super::MAX_NAME_CHARS;
use super::lex::{Bytes, count_lines, slice};
use super::read::{Job, Op, Point, StmtKind, analyse};
use crate::diagnostics::{Diagnostic, Diagnostics};
use crate::nc::text_edit::line_end_of;
use crate::nc::{NcOptions, SourceFile};
use std::collections::{HashMap, HashSet};
use std::fmt::Write as _;

pub(crate) fn page_files(files: Vec<SourceFile>, n: usize, opts: &NcOptions) -> Result<Vec<SourceFile>, Diagnostics> {
    if files.iter().all(|f| count_lines(&f.text) <= n) {
        return Ok(files);
    }
    let model = analyse(&files, opts, false)?;
    let mut names: HashSet<String> = model.jobs.iter().map(|j| j.name.clone()).collect();
    let mut out = Vec::with_capacity(files.len() + 4);
    let mut errors = Vec::new();
    for (fi, f) in files.iter().enumerate() {
        match model.jobs.iter().find(|j| j.file == fi) {
            Some(job) if job.line_count > n => match page_job(f, job, n, &mut names) {
                Ok(pages) => out.extend(pages),
                Err(d) => errors.push(d),
            },
            _ => out.push(f.clone()),
        }
    }
    if errors.is_empty() { Ok(out) } else { Err(Diagnostics(errors)) }
}

/// One page being built.
#[derive(Default)]
struct Page {
    pos: String,
    body: String,
    lines: usize,
    points: usize,
    num: HashMap<u32, u32>,
    sig: [Option<Bytes>; 5],
    has_v: bool,
    has_vj: bool,
}

fn sig_of(job: &Job, p: &Point) -> [Option<Bytes>; 5] {
    let s = job.state_of(p);
    [
        s.user.map(|x| x.1),
        s.tool.map(|x| x.1),
        s.postype.map(|x| x.1),
        s.kind.map(|x| x.1),
        s.rconf.and_then(|r| job.rconfs.get(r as usize)).map(|r| r.line),
    ]
}

fn page_job(file: &SourceFile, job: &Job, n: usize, names: &mut HashSet<String>) -> Result<Vec<SourceFile>, Diagnostic> {
    let text = file.text.as_str();
    let eol = line_end_of(text);
    let fail =
        |msg: String| Diagnostic::error(&file.name, 0, 0, "", format!("max_lines_per_file = {n}: job {}: {msg}", job.name));
    if job.has_flow {
        return Err(fail("it has program flow (JUMP, labels, IF, ...) that cannot cross into sub-jobs: expected a limit of at least its line count".into()));
    }
    if job.early_ret {
        return Err(fail("it has a RET before its end: expected a limit of at least its line count".into()));
    }
    if job.other_points > 0 {
        return Err(fail("it has base/station axis or variable positions that paging does not carry".into()));
    }
    let mut header = slice(text, job.header).to_owned();
    if !header.is_empty() && !header.ends_with('\n') {
        header.push_str(eol);
    }
    let fixed_lines = 7 + job.header_lines;
    // Statements between NOP and END, grouped so that a MOVC run stays in one page.
    let body: Vec<usize> = (0..job.stmts.len()).skip(1).collect();
    let mut units: Vec<(usize, usize)> = Vec::new();
    let mut i = 0;
    while let Some(&si) = body.get(i) {
        let mut last = si;
        if let Some(StmtKind::Move(m)) = job.stmts.get(si).map(|s| &s.kind) {
            if let Some((r, 0)) = job.moves.get(*m as usize).and_then(|mv| mv.run) {
                if let Some(&lm) = job.runs.get(r as usize).and_then(|run| run.last()) {
                    last = job.moves.get(lm as usize).map_or(si, |mv| mv.stmt as usize);
                }
            }
        }
        let last = last.max(si);
        units.push((si, last));
        i += last - si + 1;
    }
    let mut pages: Vec<Page> = Vec::new();
    let mut page = Page::default();
    for &(a, b) in &units {
        let mut cost = unit_cost(job, &page, a, b);
        if fixed_lines + page.lines + cost > n && page.lines > 0 {
            pages.push(std::mem::take(&mut page));
            cost = unit_cost(job, &page, a, b);
        }
        if fixed_lines + cost > n {
            let line = job.stmts.get(a).map_or(0, |s| s.line.no());
            return Err(fail(format!(
                "the instructions from line {line} (a MOVC arc with its points) need {} lines with the job frame: expected a larger limit",
                fixed_lines + cost
            )));
        }
        for si in a..=b {
            add_stmt(text, eol, job, &mut page, si);
        }
    }
    if page.lines > 0 {
        pages.push(page);
    }
    if fixed_lines + pages.len() > n {
        return Err(fail(format!(
            "the main job calling its {} pages would have {} lines: expected a larger limit",
            pages.len(),
            fixed_lines + pages.len()
        )));
    }
    let ext = file.name.rfind('.').map_or(".JBI", |p| file.name.get(p..).unwrap_or(".JBI"));
    let mut out = Vec::with_capacity(pages.len() + 1);
    let mut main = String::new();
    let _ = write!(main, "/JOB{eol}//NAME {}{eol}//POS{eol}///NPOS 0,0,0,0,0,0{eol}//INST{eol}{header}NOP{eol}", job.name);
    for (k, pg) in pages.iter().enumerate() {
        let name = format!("{}_{}", job.name, k + 1);
        if name.chars().count() > MAX_NAME_CHARS {
            return Err(fail(format!("the page name {name} is longer than 32 characters: expected a shorter job name")));
        }
        if !names.insert(name.clone()) {
            return Err(fail(format!("the page name {name} is already the name of a job")));
        }
        let _ = write!(main, "CALL JOB:{name}{eol}");
        let mut s = String::with_capacity(pg.pos.len() + pg.body.len() + header.len() + 64);
        let _ = write!(s, "/JOB{eol}//NAME {name}{eol}//POS{eol}///NPOS {},0,0,0,0,0{eol}", pg.points);
        s.push_str(&pg.pos);
        let _ = write!(s, "//INST{eol}{header}NOP{eol}");
        s.push_str(&pg.body);
        let _ = write!(s, "END{eol}");
        let fname = format!("{name}{ext}");
        let path = file.path.as_ref().map(|p| p.with_file_name(&fname));
        out.push(SourceFile { name: fname, path, text: s });
    }
    let _ = write!(main, "END{eol}");
    out.insert(0, SourceFile { name: file.name.clone(), path: file.path.clone(), text: main });
    Ok(out)
}

fn sig_lines(from: &[Option<Bytes>; 5], to: &[Option<Bytes>; 5]) -> usize {
    from.iter().zip(to).filter(|(a, b)| a != b && b.is_some()).count()
}

/// Lines that statements `a..=b` add to `page` (statements, new points and their pseudo lines).
fn unit_cost(job: &Job, page: &Page, a: usize, b: usize) -> usize {
    let mut sig = page.sig;
    let mut fresh: Vec<u32> = Vec::new();
    let mut cost = 0;
    for si in a..=b {
        cost += 1;
        let Some(StmtKind::Move(m)) = job.stmts.get(si).map(|s| &s.kind) else { continue };
        let Some(pi) = job.moves.get(*m as usize).and_then(|mv| mv.point) else { continue };
        if page.num.contains_key(&pi) || fresh.contains(&pi) {
            continue;
        }
        let Some(p) = job.points.get(pi as usize) else { continue };
        let to = sig_of(job, p);
        cost += sig_lines(&sig, &to) + 1;
        sig = merge_sig(&sig, &to);
        fresh.push(pi);
    }
    cost
}

fn merge_sig(from: &[Option<Bytes>; 5], to: &[Option<Bytes>; 5]) -> [Option<Bytes>; 5] {
    let mut s = *from;
    for (a, b) in s.iter_mut().zip(to) {
        if b.is_some() {
            *a = *b;
        }
    }
    s
}

fn add_stmt(text: &str, eol: &str, job: &Job, page: &mut Page, si: usize) {
    let Some(st) = job.stmts.get(si) else { return };
    page.lines += 1;
    let line_text = text.get(st.line.start()..st.line.end()).unwrap_or("");
    match &st.kind {
        StmtKind::Move(m) => {
            let Some(mv) = job.moves.get(*m as usize) else { return };
            let Some(pi) = mv.point else { return };
            let num = match page.num.get(&pi) {
                Some(&k) => k,
                None => {
                    let k = page.points as u32;
                    let Some(p) = job.points.get(pi as usize) else { return };
                    let to = sig_of(job, p);
                    for (a, b) in page.sig.iter().zip(&to) {
                        if a != b {
                            if let Some(l) = b {
                                page.pos.push_str(slice(text, *l));
                                page.pos.push_str(eol);
                                page.lines += 1;
                            }
                        }
                    }
                    page.sig = merge_sig(&page.sig, &to);
                    let _ = write!(page.pos, "C{k:05}={}{eol}", slice(text, p.values));
                    page.lines += 1;
                    page.points += 1;
                    page.num.insert(pi, k);
                    k
                }
            };
            let has = if mv.op == Op::J { &mut page.has_vj } else { &mut page.has_v };
            let mut s = String::with_capacity(line_text.len() + 12);
            s.push_str(text.get(st.line.start()..mv.digits.s()).unwrap_or(""));
            let w = (mv.digits.e() - mv.digits.s()).max(5);
            let _ = write!(s, "{num:0w$}");
            s.push_str(text.get(mv.digits.e()..mv.target_end).unwrap_or(""));
            if mv.own.is_none() && !*has {
                if let Some(src) = job.speed(mv.speed) {
                    let _ = write!(s, " {}={}", src.key.word(), slice(text, src.value));
                }
            }
            *has = true;
            s.push_str(text.get(mv.target_end..st.line.end()).unwrap_or(""));
            page.body.push_str(&s);
        }
        StmtKind::Speed { v, vj } => {
            page.has_v |= *v;
            page.has_vj |= *vj;
            page.body.push_str(line_text);
        }
        _ => page.body.push_str(line_text),
    }
    page.body.push_str(eol);
}
