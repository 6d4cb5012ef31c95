//! APT CLDATA lexer: the tokens of one statement (words, numbers, `/`, `,`) with their byte
//! ranges, and the statement's parameter list.

use super::MAX_PARAMETERS;
use super::read::Reader;

#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Kind {
    Word,
    Num(f64),
    Slash,
    Comma,
}

#[derive(Debug, Clone, Copy)]
pub(super) struct Tok {
    pub(super) kind: Kind,
    pub(super) start: usize,
    pub(super) end: usize,
    pub(super) line_no: usize,
    pub(super) line_start: usize,
}

/// Most parameters of an interpreted statement (GOTO, FEDRAT, MOVARC, ...).
const MAX_ITEMS: usize = 16;

/// Up to [`MAX_ITEMS`] values without allocating.
#[derive(Debug, Clone, Copy)]
pub(super) struct Small<T: Copy> {
    items: [T; MAX_ITEMS],
    n: usize,
}

impl<T: Copy> Small<T> {
    fn new(fill: T) -> Self {
        Small { items: [fill; MAX_ITEMS], n: 0 }
    }

    /// Add `v`; false when full.
    fn push(&mut self, v: T) -> bool {
        match self.items.get_mut(self.n) {
            Some(slot) => {
                *slot = v;
                self.n += 1;
                true
            }
            None => false,
        }
    }
}

impl<'a, T: Copy> IntoIterator for &'a Small<T> {
    type Item = &'a T;
    type IntoIter = std::slice::Iter<'a, T>;
    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

impl<T: Copy> std::ops::Deref for Small<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        self.items.get(..self.n).unwrap_or(&[])
    }
}

const NO_TOK: Tok = Tok { kind: Kind::Comma, start: 0, end: 0, line_no: 0, line_start: 0 };

/// One statement: its lines' content ranges (without `$`, comments and line ends).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Stmt {
    /// Offset of the major word.
    pub(super) start: usize,
    /// End of the last content.
    pub(super) end: usize,
    pub(super) line_no: usize,
    pub(super) line_start: usize,
}

pub(super) fn is_blank(c: u8) -> bool {
    matches!(c, b' ' | b'\t' | b'\r' | 0x0b | 0x0c)
}

pub(super) fn word_at(b: &[u8], mut i: usize) -> (usize, usize) {
    while i < b.len() && is_blank(b[i]) {
        i += 1;
    }
    let s = i;
    while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
        i += 1;
    }
    (s, i)
}

impl Reader<'_, '_> {
    /// Tokenize the content range `a..b` of one line.
    fn lex_error(&mut self, line_no: usize, line_start: usize, offset: usize, message: String) {
        if self.lex_errors.len() < 5 {
            self.lex_errors.push((line_no, line_start, offset, message));
        }
    }

    pub(super) fn tokenize(&mut self, a: usize, b: usize, line_no: usize, line_start: usize) {
        let bytes = self.text.as_bytes();
        let mut i = a;
        while i < b && !self.stop {
            let c = bytes[i];
            if is_blank(c) {
                i += 1;
                continue;
            }
            let start = i;
            let kind = match c {
                b'/' => {
                    i += 1;
                    Kind::Slash
                }
                b',' => {
                    i += 1;
                    Kind::Comma
                }
                _ if c.is_ascii_alphabetic() || c == b'_' => {
                    while i < b && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_') {
                        i += 1;
                    }
                    Kind::Word
                }
                b'0'..=b'9' | b'.' | b'+' | b'-' => {
                    i += 1;
                    while i < b && (bytes[i].is_ascii_digit() || bytes[i] == b'.') {
                        i += 1;
                    }
                    if i + 1 < b
                        && (bytes[i] == b'E' || bytes[i] == b'e')
                        && (bytes[i + 1].is_ascii_digit() || matches!(bytes[i + 1], b'+' | b'-'))
                    {
                        i += 2;
                        while i < b && bytes[i].is_ascii_digit() {
                            i += 1;
                        }
                    }
                    let s = &self.text[start..i];
                    let (negative, digits) = match s.as_bytes().first() {
                        Some(b'-') => (true, &s[1..]),
                        Some(b'+') => (false, &s[1..]),
                        _ => (false, s),
                    };
                    let value = if digits.bytes().all(|c| c.is_ascii_digit() || c == b'.') {
                        crate::nc::gcode_program::lex::parse_decimal(digits).map(|v| if negative { -v } else { v })
                    } else {
                        s.parse::<f64>().ok()
                    };
                    match value {
                        Some(v) if v.is_finite() && s.len() <= 64 => Kind::Num(v),
                        _ => {
                            let msg =
                                format!("malformed number '{s}': expected digits with at most one '.' and an optional exponent");
                            self.lex_error(line_no, line_start, start, msg);
                            continue;
                        }
                    }
                }
                _ => {
                    let ch = self.text.get(i..).and_then(|s| s.chars().next()).unwrap_or('\u{fffd}');
                    let msg = format!("unexpected character '{}': expected a word, a number, '/' or ','", ch.escape_debug());
                    self.lex_error(line_no, line_start, start, msg);
                    i += ch.len_utf8().max(1);
                    continue;
                }
            };
            if self.toks.len() >= MAX_PARAMETERS * 2 {
                self.lex_error(line_no, line_start, start, format!("statement with more than {MAX_PARAMETERS} parameters"));
                return;
            }
            self.toks.push(Tok { kind, start, end: i, line_no, line_start });
        }
    }

    /// Parameters after the major word: items separated by commas.
    pub(super) fn params(&mut self, stmt: &Stmt) -> Option<Small<Tok>> {
        let toks = std::mem::take(&mut self.toks);
        let mut out = Small::new(NO_TOK);
        let mut i = 1;
        if toks.get(1).is_some_and(|t| t.kind == Kind::Slash) {
            i = 2;
        }
        let mut expect_item = true;
        let mut ok = true;
        for t in toks.iter().skip(i) {
            match (t.kind, expect_item) {
                (Kind::Comma, true) => {
                    self.err_tok(t, "empty parameter: expected a number or a word before ','".into());
                    ok = false;
                    break;
                }
                (Kind::Comma, false) => expect_item = true,
                (Kind::Slash, _) => {
                    self.err_tok(t, "unexpected '/': expected ',' between parameters".into());
                    ok = false;
                    break;
                }
                (_, true) => {
                    if !out.push(*t) {
                        self.err_tok(t, format!("more than {MAX_ITEMS} parameters: expected fewer for this statement"));
                        ok = false;
                        break;
                    }
                    expect_item = false;
                }
                (_, false) => {
                    self.err_tok(t, "expected ',' between parameters".into());
                    ok = false;
                    break;
                }
            }
        }
        if ok && expect_item && !out.is_empty() {
            self.err_stmt(stmt, "statement ends with ',': expected a parameter after it".into());
            ok = false;
        }
        self.toks = toks;
        ok.then_some(out)
    }

    pub(super) fn word_is(&self, t: &Tok, w: &str) -> bool {
        t.kind == Kind::Word && self.text.get(t.start..t.end).is_some_and(|s| s.eq_ignore_ascii_case(w))
    }

    pub(super) fn numbers(
        &mut self,
        stmt: &Stmt,
        params: &[Tok],
        what: &str,
        counts: &[usize],
    ) -> Option<Small<(f64, (usize, usize))>> {
        let mut v = Small::new((0.0, (0, 0)));
        for p in params {
            match p.kind {
                Kind::Num(x) => {
                    v.push((x, (p.start, p.end)));
                }
                _ => {
                    let w = self.text.get(p.start..p.end).unwrap_or("").to_owned();
                    self.err_tok(p, format!("{what}: expected a number, found '{w}'"));
                    return None;
                }
            }
        }
        if !counts.contains(&v.len()) {
            let list: Vec<String> = counts.iter().map(|c| c.to_string()).collect();
            self.err_stmt(stmt, format!("{what} has {} values: expected {}", v.len(), list.join(" or ")));
            return None;
        }
        Some(v)
    }
}
