//! INFORM lexing: lines, byte ranges, trimmed words, decimals and the `key=value` tokens of a
//! statement.

/// A byte range `s..e` of a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub(crate) struct Bytes {
    s: u32,
    e: u32,
}

impl Bytes {
    /// (Files are at most 4 GiB, see `parse_job` in [`super::read`].)
    pub fn new(s: usize, e: usize) -> Self {
        Bytes { s: s as u32, e: e as u32 }
    }
    pub fn s(&self) -> usize {
        self.s as usize
    }
    pub fn e(&self) -> usize {
        self.e as usize
    }
}

/// One line: `start..end` without the line end, `next` = start of the next line, `no` 1-based.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Line {
    pub start: u32,
    pub end: u32,
    pub next: u32,
    pub no: u32,
}

impl Line {
    pub fn start(&self) -> usize {
        self.start as usize
    }
    pub fn end(&self) -> usize {
        self.end as usize
    }
    pub fn next(&self) -> usize {
        self.next as usize
    }
    pub fn no(&self) -> usize {
        self.no as usize
    }
}

pub(crate) struct Lines<'a> {
    text: &'a str,
    pos: usize,
    no: usize,
}

pub(crate) fn lines(text: &str) -> Lines<'_> {
    Lines { text, pos: 0, no: 0 }
}

impl Iterator for Lines<'_> {
    type Item = Line;
    fn next(&mut self) -> Option<Line> {
        let len = self.text.len();
        if self.pos >= len {
            return None;
        }
        let rest = self.text.get(self.pos..).unwrap_or("");
        let (mut end, next) = match rest.find('\n') {
            Some(i) => (self.pos + i, self.pos + i + 1),
            None => (len, len),
        };
        if end > self.pos && self.text.as_bytes().get(end - 1) == Some(&b'\r') {
            end -= 1;
        }
        self.no += 1;
        let line = Line { start: self.pos as u32, end: end as u32, next: next as u32, no: self.no as u32 };
        self.pos = next;
        Some(line)
    }
}

pub(crate) fn count_lines(text: &str) -> usize {
    let n = text.bytes().filter(|&b| b == b'\n').count();
    if text.is_empty() || text.ends_with('\n') { n } else { n + 1 }
}

pub(crate) fn is_ws(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | 0x0b | 0x0c)
}

/// The line without leading and trailing blanks (and a byte-order mark at the file start).
pub(crate) fn trimmed(text: &str, line: &Line) -> Bytes {
    let b = text.as_bytes();
    let (mut s, mut e) = (line.start(), line.end());
    if s == 0 && text.starts_with('\u{feff}') {
        s = 3.min(e);
    }
    while s < e && b.get(s).is_some_and(|&c| is_ws(c)) {
        s += 1;
    }
    while e > s && b.get(e - 1).is_some_and(|&c| is_ws(c)) {
        e -= 1;
    }
    Bytes::new(s, e)
}

pub(crate) fn skip_ws(b: &[u8], mut i: usize, end: usize) -> usize {
    while i < end && b.get(i).is_some_and(|&c| is_ws(c)) {
        i += 1;
    }
    i
}

/// First word of `r` and the rest (trimmed).
pub(crate) fn split_word(text: &str, r: Bytes) -> (Bytes, Bytes) {
    let b = text.as_bytes();
    let mut i = r.s();
    while i < r.e() && b.get(i).is_some_and(|&c| !is_ws(c)) {
        i += 1;
    }
    (Bytes::new(r.s(), i), Bytes::new(skip_ws(b, i, r.e()), r.e()))
}

pub(crate) fn slice(text: &str, r: Bytes) -> &str {
    text.get(r.s()..r.e()).unwrap_or("")
}

const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21,
    1e22,
];

/// A decimal as INFORM writes it: optional sign, digits, optional fraction, no exponent.
/// Short numbers are converted exactly (integer mantissa divided by an exact power of ten).
pub(crate) fn parse_decimal(s: &str) -> Option<f64> {
    let b = s.as_bytes();
    let (neg, mut i) = match b.first() {
        Some(b'-') => (true, 1),
        Some(b'+') => (false, 1),
        _ => (false, 0),
    };
    let (mut mant, mut digits, mut frac, mut dot) = (0u64, 0usize, 0usize, false);
    while let Some(&c) = b.get(i) {
        match c {
            b'0'..=b'9' => {
                digits += 1;
                if dot {
                    frac += 1;
                }
                if digits <= 15 {
                    mant = mant * 10 + u64::from(c - b'0');
                }
            }
            b'.' if !dot => dot = true,
            _ => return None,
        }
        i += 1;
    }
    if digits == 0 {
        return None;
    }
    let v = match POW10.get(frac) {
        Some(p) if digits <= 15 => mant as f64 / p,
        _ => s.parse::<f64>().ok()?,
    };
    let v = if neg { -v } else { v };
    v.is_finite().then_some(v)
}

pub(crate) fn parse_uint(s: &str) -> Option<u64> {
    if s.is_empty() || s.len() > 15 || !s.bytes().all(|c| c.is_ascii_digit()) {
        return None;
    }
    s.parse().ok()
}

pub(crate) fn decimals(s: &str) -> usize {
    s.find('.').map_or(0, |p| s.len() - p - 1)
}

/// A token of a statement: a word (`key`) or `key=value` (blanks around `=` allowed).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Tok {
    pub key: Bytes,
    pub value: Option<Bytes>,
}

impl Tok {
    pub fn end(&self) -> usize {
        self.value.map_or(self.key.e(), |v| v.e())
    }
}

pub(crate) fn tokens(text: &str, r: Bytes, out: &mut Vec<Tok>) {
    out.clear();
    let b = text.as_bytes();
    let mut i = r.s();
    loop {
        i = skip_ws(b, i, r.e());
        if i >= r.e() {
            break;
        }
        let ks = i;
        while i < r.e() && b.get(i).is_some_and(|&c| !is_ws(c) && c != b'=') {
            i += 1;
        }
        let ke = i;
        let j = skip_ws(b, i, r.e());
        if j < r.e() && b.get(j) == Some(&b'=') {
            let vs = skip_ws(b, j + 1, r.e());
            let mut k = vs;
            while k < r.e() && b.get(k).is_some_and(|&c| !is_ws(c)) {
                k += 1;
            }
            out.push(Tok { key: Bytes::new(ks, ke), value: Some(Bytes::new(vs, k)) });
            i = k;
        } else {
            out.push(Tok { key: Bytes::new(ks, ke), value: None });
        }
    }
}

/// `C00012` -> 12 (1 to 5 digits after the letters `prefix`).
pub(crate) fn point_ref(t: &str, prefix: &str) -> Option<u32> {
    let digits = t.strip_prefix(prefix)?;
    if digits.is_empty() || digits.len() > 5 || !digits.bytes().all(|c| c.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}
