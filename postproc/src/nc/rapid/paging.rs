//! Paging: a file longer than `max_lines_per_file` lines gets its long PROC bodies moved into
//! new modules, one page per file, called from where the body was.
//!
//! For each file over the limit (one module per file), PROCs are paged largest body first until
//! the file fits: the body is cut between statements (whole lines; comment lines go with the
//! statement after them; an IF..ENDIF block is one statement) into chunks that fit a page, each
//! chunk becomes `PROC <proc>_<j>()` (e.g. `main_1`, `main_2`) in a new module
//! `<Module>_<k>` (file `<stem>_<k>.<ext>` beside the original, with its `%%%` header if it has
//! one), and the body is replaced by the calls `main_1;`, `main_2;`, ... at its indentation.
//! robtarget/jointtarget declarations used only inside one chunk move with it (so a CAM program
//! with thousands of declared targets fits too). Names are made unique against every name
//! declared in the files.
//!
//! Paged PROCs must have no parameters, no local data, no RETURN, no GOTO or labels and no
//! statement on their header or ENDPROC line; chunks must not use LOCAL data or routines of their
//! module that stay behind. Otherwise, or when a file still does not fit (too many declarations
//! or routines outside the paged bodies, or one statement group longer than a page), the result
//! is an error that says why. Note: an ERROR handler of a paged PROC stays in it; errors in a
//! page propagate to it, and its RETRY then retries the page call.

use super::lex::{Kind, Lexer};
use super::read::{DType, Diags, Model, RKind, Value, lower, parse_files};
use crate::diagnostics::{Diagnostic, Diagnostics};
use crate::nc::text_edit::{TextEdit, apply_edits, line_end_of};
use crate::nc::{SourceFile, SourceSpan};
use std::collections::{HashMap, HashSet};

/// Line starts of a text (1-based lines).
struct Lines {
    starts: Vec<usize>,
    len: usize,
}

impl Lines {
    fn new(text: &str) -> Self {
        let mut starts = vec![0];
        starts.extend(text.bytes().enumerate().filter(|(_, b)| *b == b'\n').map(|(i, _)| i + 1));
        if starts.last() == Some(&text.len()) && starts.len() > 1 {
            starts.pop();
        }
        if text.is_empty() {
            starts.clear();
        }
        Lines { starts, len: text.len() }
    }
    fn count(&self) -> usize {
        self.starts.len()
    }
    /// Byte offset where 1-based `line` starts.
    fn start(&self, line: usize) -> usize {
        self.starts.get(line.saturating_sub(1)).copied().unwrap_or(self.len)
    }
    /// Byte offset after `line` (its line end included).
    fn end(&self, line: usize) -> usize {
        self.starts.get(line).copied().unwrap_or(self.len)
    }
}

/// Lines of a text (a last line without line end counts).
pub fn line_count(text: &str) -> usize {
    Lines::new(text).count()
}

/// `text[a..b]`, or "" when the range is not in the text.
fn cut(text: &str, a: usize, b: usize) -> &str {
    text.get(a..b).unwrap_or("")
}

fn whitespace(s: &str) -> bool {
    s.chars().all(|c| c == ' ' || c == '\t' || c == '\r' || c == '\n')
}

/// A PROC that can be paged: routine, first and last body line, statement groups (line ranges).
type Candidate = (usize, usize, usize, Vec<(usize, usize)>);

/// One page: a chunk of a PROC body.
struct Chunk {
    first: usize,
    last: usize,
    decls: Vec<usize>,
    proc_name: String,
    module_name: String,
    page: usize,
}

struct PagedRoutine {
    routine: usize,
    body_first: usize,
    body_last: usize,
    indent: String,
    chunks: Vec<Chunk>,
}

fn unique(base: &str, names: &mut HashSet<String>) -> String {
    let cut = |s: &str, room: usize| s.chars().take(room).collect::<String>();
    for k in 0usize.. {
        let suffix = if k == 0 { String::new() } else { format!("_{k}") };
        let name = format!("{}{suffix}", cut(base, 32usize.saturating_sub(suffix.len())));
        if names.insert(name.to_ascii_lowercase()) {
            return name;
        }
    }
    base.to_owned()
}

/// Split every file longer than `n` lines (see the module documentation).
pub(crate) fn paginate(files: Vec<SourceFile>, n: usize) -> Result<Vec<SourceFile>, Diagnostics> {
    let first_name = files.first().map_or(String::new(), |f| f.name.clone());
    if n == 0 {
        return Err(Diagnostics(vec![Diagnostic::error(&first_name, 0, 0, "", "max_lines_per_file must be at least 1")]));
    }
    if files.iter().all(|f| line_count(&f.text) <= n) {
        return Ok(files);
    }
    let mut diags = Diags::default();
    let model = parse_files(&files, &mut diags);
    if !diags.errors.is_empty() {
        return Err(Diagnostics(diags.errors));
    }
    let refs = references(&files, &model);
    let mut names = model.declared_names();
    let mut out = Vec::with_capacity(files.len() + 4);
    let mut errors = Vec::new();
    for (fi, f) in files.iter().enumerate() {
        if line_count(&f.text) <= n {
            out.push(f.clone());
            continue;
        }
        match page_file(&files, fi, n, &model, &refs, &mut names) {
            Ok(mut v) => out.append(&mut v),
            Err(e) => errors.push(e),
        }
    }
    if errors.is_empty() { Ok(out) } else { Err(Diagnostics(errors)) }
}

/// Every use of a module-level name (data or routine): lower-case name -> (file, offset).
fn references(files: &[SourceFile], model: &Model) -> HashMap<String, Vec<(usize, usize)>> {
    let mut out: HashMap<String, Vec<(usize, usize)>> = HashMap::new();
    let mut buf = String::new();
    for (fi, f) in files.iter().enumerate() {
        let header = model.files.get(fi).map_or(0, |x| x.header_end);
        let mut lex = Lexer::new(&f.text, header);
        let mut prev = Kind::Eof;
        let mut prev_dot = false;
        loop {
            let t = lex.next_tok();
            if t.kind == Kind::Eof {
                break;
            }
            if t.kind == Kind::Ident && prev != Kind::Backslash && !prev_dot {
                let lc = lower(&f.text[t.s()..t.e()], &mut buf);
                if model.globals.contains_key(lc) || model.routine_names.contains_key(lc) {
                    out.entry(lc.to_owned()).or_default().push((fi, t.s()));
                }
            }
            prev_dot = t.kind == Kind::Op && &f.text[t.s()..t.e()] == ".";
            prev = t.kind;
        }
    }
    out
}

fn page_file(
    files: &[SourceFile],
    fi: usize,
    n: usize,
    model: &Model,
    refs: &HashMap<String, Vec<(usize, usize)>>,
    names: &mut HashSet<String>,
) -> Result<Vec<SourceFile>, Diagnostic> {
    let f = &files[fi];
    let text = f.text.as_str();
    let lines = Lines::new(text);
    let total = lines.count();
    let fail = |msg: String| {
        Diagnostic::error(&f.name, 0, 0, "", format!("cannot page {} ({total} lines, max_lines_per_file = {n}): {msg}", f.name))
    };
    let modules: Vec<usize> = (0..model.modules.len()).filter(|&m| model.modules[m].file == fi).collect();
    let [module] = modules.as_slice() else {
        return Err(fail(format!("expected one module in the file, found {}", modules.len())));
    };
    let module = *module;
    let mi = &model.modules[module];
    let header_end = model.files.get(fi).map_or(0, |x| x.header_end);
    let header = cut(text, 0, header_end);
    let header_lines = line_count(header);
    let overhead = header_lines + 4;
    if n <= overhead {
        return Err(fail(format!(
            "a page needs at least {} lines (MODULE, PROC, ENDPROC, ENDMODULE{})",
            overhead + 1,
            if header_lines > 0 { " and the %%% header" } else { "" }
        )));
    }
    let budget = n - overhead;
    let line_of = |off: usize| lines.starts.partition_point(|&s| s <= off);

    // Declarations that can move with their only user.
    let mut movable: HashMap<usize, (usize, (usize, usize))> = HashMap::new(); // decl -> (routine, first and last use line)
    for &d in &mi.decls {
        let decl = &model.decls[d];
        if !matches!(decl.dtype, DType::Robtarget | DType::Jointtarget) || matches!(decl.value, Value::Missing) {
            continue;
        }
        let (l0, l1) = (decl.line as usize, decl.last_line as usize);
        let before = cut(text, lines.start(l0), decl.stmt.s());
        let after = cut(text, decl.stmt.e(), lines.end(l1));
        let after_ok = whitespace(after) || after.trim_start().starts_with('!');
        if !whitespace(before) || !after_ok {
            continue;
        }
        let Some(uses) = refs.get(&decl.name_lc) else { continue };
        let uses: Vec<&(usize, usize)> = uses.iter().filter(|(uf, off)| !(*uf == fi && *off == decl.name.s())).collect();
        if uses.is_empty() || uses.iter().any(|(uf, _)| *uf != fi) {
            continue;
        }
        let ref_lines: Vec<usize> = uses.iter().map(|(_, off)| line_of(*off)).collect();
        let (lo, hi) = (ref_lines.iter().copied().min().unwrap_or(0), ref_lines.iter().copied().max().unwrap_or(0));
        let k = mi.routines.partition_point(|&r| (model.routines[r].line as usize) < lo);
        let routine = k.checked_sub(1).and_then(|k| mi.routines.get(k)).copied().filter(|&r| {
            let rt = &model.routines[r];
            lo > rt.line as usize && hi < rt.end_line as usize
        });
        if let Some(r) = routine {
            movable.insert(d, (r, (lo, hi)));
        }
    }

    // Candidate PROCs, largest body first.
    let mut cands: Vec<Candidate> = Vec::new();
    for &r in &mi.routines {
        let rt = &model.routines[r];
        if rt.kind != RKind::Proc
            || rt.has_params
            || rt.has_label_or_goto
            || rt.has_return
            || !rt.decls.is_empty()
            || rt.tops.is_empty()
        {
            continue;
        }
        let body_first = rt.header_line as usize + 1;
        let end_line = rt.body_end_line as usize;
        if end_line <= body_first || !whitespace(cut(text, lines.start(end_line), rt.body_end as usize)) {
            continue;
        }
        let body_last = end_line - 1;
        if rt.tops.first().is_some_and(|t| (t.line as usize) < body_first)
            || rt.tops.last().is_some_and(|t| t.last_line as usize > body_last)
        {
            continue;
        }
        let mut groups: Vec<(usize, usize)> = Vec::new(); // statement line ranges
        for t in &rt.tops {
            let (a, b) = (t.line as usize, t.last_line as usize);
            match groups.last_mut() {
                Some(g) if a <= g.1 => g.1 = g.1.max(b),
                _ => groups.push((a, b)),
            }
        }
        let mut units = Vec::with_capacity(groups.len());
        let mut start = body_first;
        for (k, g) in groups.iter().enumerate() {
            let end = if k + 1 == groups.len() { body_last } else { g.1 };
            units.push((start, end));
            start = end + 1;
        }
        cands.push((r, body_first, body_last, units));
    }
    cands.sort_by_key(|c| std::cmp::Reverse(c.2 + 1 - c.1));

    let mut remaining = total;
    let mut plans: Vec<PagedRoutine> = Vec::new();
    let mut page_no = 0usize;
    for (r, body_first, body_last, units) in cands {
        if remaining <= n {
            break;
        }
        let rt = &model.routines[r];
        // declarations used only in this routine, by the unit of their first use
        let mine: Vec<(usize, (usize, usize))> =
            movable.iter().filter(|(_, (dr, _))| *dr == r).map(|(&d, &(_, l))| (d, l)).collect();
        let unit_of = |line: usize| units.partition_point(|&(a, _)| a <= line).checked_sub(1).filter(|&u| units[u].1 >= line);
        let mut first_use: HashMap<usize, Vec<usize>> = HashMap::new(); // unit -> decls
        for &(d, (lo, _)) in &mine {
            if let Some(u) = unit_of(lo) {
                first_use.entry(u).or_default().push(d);
            }
        }
        let decl_lines = |d: usize| (model.decls[d].last_line - model.decls[d].line + 1) as usize;
        let mut chunks: Vec<(usize, usize)> = Vec::new(); // unit ranges
        let mut size = 0usize;
        for (u, &(a, b)) in units.iter().enumerate() {
            let est = b + 1 - a + first_use.get(&u).map_or(0, |v| v.iter().map(|&d| decl_lines(d)).sum());
            if est > budget {
                return Err(fail(format!(
                    "the statements on lines {a}..{b} need {est} lines on one page, more than the {budget} a page has"
                )));
            }
            match chunks.last_mut() {
                Some(c) if size + est <= budget => {
                    c.1 = u;
                    size += est;
                }
                _ => {
                    chunks.push((u, u));
                    size = est;
                }
            }
        }
        let rname = rt.name.text(text).to_owned();
        let mut plan_chunks = Vec::new();
        let mut moved_lines = 0usize;
        let mut by_chunk: Vec<Vec<usize>> = vec![Vec::new(); chunks.len()];
        for &(d, (lo, hi)) in &mine {
            let c = chunks.partition_point(|&(u0, _)| units[u0].0 <= lo).checked_sub(1);
            if let Some(c) = c.filter(|&c| units[chunks[c].1].1 >= hi) {
                by_chunk[c].push(d);
            }
        }
        for (j, &(u0, u1)) in chunks.iter().enumerate() {
            let (first, last) = (units[u0].0, units[u1].1);
            let mut decls = std::mem::take(&mut by_chunk[j]);
            decls.sort_unstable();
            moved_lines += decls.iter().map(|&d| decl_lines(d)).sum::<usize>();
            page_no += 1;
            let mname = mi.name.text(text);
            plan_chunks.push(Chunk {
                first,
                last,
                decls,
                proc_name: unique(&format!("{rname}_{}", j + 1), names),
                module_name: unique(&format!("{mname}_{page_no}"), names),
                page: page_no,
            });
        }
        let indent = super::write::indent_at(text, rt.tops.first().map_or(0, |t| t.start as usize)).to_owned();
        remaining = (remaining + plan_chunks.len()).saturating_sub(body_last + 1 - body_first + moved_lines);
        plans.push(PagedRoutine { routine: r, body_first, body_last, indent, chunks: plan_chunks });
    }
    if plans.is_empty() {
        return Err(fail(
            "no PROC can be paged (paged PROCs need statements and no parameters, local data, RETURN or GOTO)".into(),
        ));
    }
    if remaining > n {
        return Err(fail(format!(
            "{remaining} lines remain after paging the PROC bodies (declarations, other routines and the calls)"
        )));
    }

    // LOCAL names of the module used in a chunk that do not move with it.
    let mut all: Vec<&Chunk> = plans.iter().flat_map(|p| p.chunks.iter()).collect();
    all.sort_by_key(|c| c.first);
    for (name, uses) in refs {
        let local_decls: Vec<usize> = model.globals.get(name).map_or(Vec::new(), |v| {
            v.iter().copied().filter(|&d| model.decls[d].module == module && model.decls[d].local).collect()
        });
        let local_routine = model
            .routine_names
            .get(name)
            .is_some_and(|v| v.iter().any(|&r| model.routines[r].module == module && model.routines[r].local));
        if local_decls.is_empty() && !local_routine {
            continue;
        }
        for &(uf, off) in uses {
            if uf != fi {
                continue;
            }
            let line = line_of(off);
            let Some(c) = all.partition_point(|c| c.first <= line).checked_sub(1).map(|k| all[k]).filter(|c| c.last >= line)
            else {
                continue;
            };
            if local_routine || local_decls.iter().any(|d| !c.decls.contains(d)) {
                return Err(fail(format!(
                    "line {line} uses the LOCAL {name} of module {}: a page in another module cannot see it",
                    mi.name.text(text)
                )));
            }
        }
    }

    // The original file: bodies replaced by calls, moved declarations removed.
    let le = line_end_of(text);
    let mut edits = Vec::new();
    let span = |start: usize, end: usize| SourceSpan { file: 0, start, end, line: 0 };
    for p in &plans {
        let calls: String = p.chunks.iter().map(|c| format!("{}{};{le}", p.indent, c.proc_name)).collect();
        edits.push(TextEdit { span: span(lines.start(p.body_first), lines.end(p.body_last)), text: calls });
        for c in &p.chunks {
            for &d in &c.decls {
                let decl = &model.decls[d];
                edits.push(TextEdit {
                    span: span(lines.start(decl.line as usize), lines.end(decl.last_line as usize)),
                    text: String::new(),
                });
            }
        }
    }
    let main = apply_edits(std::slice::from_ref(f), &edits)
        .map_err(|e| fail(format!("internal paging error: {e}")))?
        .pop()
        .ok_or_else(|| fail("internal paging error".into()))?;
    let mut out = vec![main];
    // The pages.
    let attrs = cut(text, mi.name.e(), mi.header_end as usize);
    let (dir, stem, ext) = split_name(&f.name);
    for p in &plans {
        let rt = &model.routines[p.routine];
        let pindent = super::write::indent_at(text, rt.start as usize);
        for c in &p.chunks {
            let mut s = String::with_capacity(lines.end(c.last) - lines.start(c.first) + 256);
            s.push_str(header);
            s.push_str(&format!("MODULE {}{attrs}{le}", c.module_name));
            for &d in &c.decls {
                let decl = &model.decls[d];
                s.push_str(cut(text, lines.start(decl.line as usize), lines.end(decl.last_line as usize)));
                if !s.ends_with('\n') {
                    s.push_str(le);
                }
            }
            s.push_str(&format!("{pindent}PROC {}(){le}", c.proc_name));
            s.push_str(cut(text, lines.start(c.first), lines.end(c.last)));
            if !s.ends_with('\n') {
                s.push_str(le);
            }
            s.push_str(&format!("{pindent}ENDPROC{le}ENDMODULE{le}"));
            let suffix = c.page;
            let name = format!("{dir}{stem}_{suffix}{ext}");
            let path = f.path.as_ref().map(|p| p.with_file_name(format!("{stem}_{suffix}{ext}")));
            out.push(SourceFile { name, path, text: s });
        }
    }
    Ok(out)
}

/// `dir/`, `stem`, `.ext` of a file name.
fn split_name(name: &str) -> (&str, &str, &str) {
    let cut = name.rfind(['/', '\\']).map_or(0, |i| i + 1);
    let (dir, base) = name.split_at(cut);
    match base.rfind('.') {
        Some(i) if i > 0 => (dir, &base[..i], &base[i..]),
        _ => (dir, base, ""),
    }
}
