//! Fanuc LS lexing: byte scanning (blanks, continuation `:`, names, numbers, case-insensitive
//! words) and the tokens of a `/POS` entry body.

pub(crate) fn byte(b: &[u8], i: usize) -> u8 {
    b.get(i).copied().unwrap_or(0)
}

pub(crate) fn is_blank(c: u8) -> bool {
    c == b' ' || c == b'\t' || c == b'\r'
}

pub(crate) fn is_ident(c: u8) -> bool {
    c.is_ascii_alphanumeric() || c == b'_' || c == b'$'
}

/// Skip blanks and line breaks, and the continuation `:` that starts a physical line.
pub(crate) fn skip_ws(b: &[u8], mut i: usize, end: usize) -> usize {
    while i < end {
        let c = b[i];
        if is_blank(c) {
            i += 1;
        } else if c == b'\n' {
            i += 1;
            while i < end && is_blank(b[i]) {
                i += 1;
            }
            if i < end && b[i] == b':' {
                i += 1;
            }
        } else {
            break;
        }
    }
    i
}

pub(crate) fn skip_blanks(b: &[u8], mut i: usize, end: usize) -> usize {
    while i < end && is_blank(b[i]) {
        i += 1;
    }
    i
}

pub(crate) fn ident_end(b: &[u8], mut i: usize, end: usize) -> usize {
    while i < end && is_ident(b[i]) {
        i += 1;
    }
    i
}

pub(crate) fn digits_end(b: &[u8], mut i: usize, end: usize) -> usize {
    while i < end && b[i].is_ascii_digit() {
        i += 1;
    }
    i
}

/// A decimal number `[+-]digits[.digits]` or `[+-].digits` at `i`: its end.
pub(crate) fn number_end(b: &[u8], i: usize, end: usize) -> Option<usize> {
    let mut j = i;
    if j < end && (b[j] == b'-' || b[j] == b'+') {
        j += 1;
    }
    let d0 = j;
    j = digits_end(b, j, end);
    let mut nd = j - d0;
    if j < end && b[j] == b'.' {
        let k = digits_end(b, j + 1, end);
        nd += k - j - 1;
        j = k;
    }
    (nd > 0).then_some(j)
}

pub(crate) fn parse_f64(text: &str, start: usize, end: usize) -> Option<f64> {
    text.get(start..end)?.parse::<f64>().ok().filter(|v| v.is_finite())
}

pub(crate) fn parse_u32(text: &str, start: usize, end: usize) -> Option<u32> {
    text.get(start..end)?.parse::<u32>().ok()
}

/// Digits after the decimal point of the number `s`.
pub(crate) fn decimals_of(s: &str) -> usize {
    s.find('.').map_or(0, |p| s.len() - p - 1)
}

pub(crate) fn eq_ic(a: &[u8], b: &str) -> bool {
    a.eq_ignore_ascii_case(b.as_bytes())
}

pub(crate) fn starts_ic(a: &[u8], b: &str) -> bool {
    a.len() >= b.len() && a[..b.len()].eq_ignore_ascii_case(b.as_bytes())
}

/// Tokens of a position entry body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Tok {
    Ident,
    Num,
    Str,
    Punct(u8),
}

pub(crate) fn next_tok(b: &[u8], mut i: usize, end: usize) -> Option<(Tok, usize, usize)> {
    while i < end && (is_blank(b[i]) || b[i] == b'\n') {
        i += 1;
    }
    if i >= end {
        return None;
    }
    let c = b[i];
    if c.is_ascii_alphabetic() || c == b'_' {
        return Some((Tok::Ident, i, ident_end(b, i, end)));
    }
    if c == b'\'' || c == b'"' {
        let close = b[i + 1..end].iter().position(|&x| x == c || x == b'\n').map_or(end, |p| i + 1 + p);
        return Some((Tok::Str, i, (close + 1).min(end)));
    }
    if let Some(e) = number_end(b, i, end) {
        return Some((Tok::Num, i, e));
    }
    let mut e = i + 1;
    // Whole UTF-8 chars: skip continuation bytes.
    while e < end && (b[e] & 0xC0) == 0x80 {
        e += 1;
    }
    Some((Tok::Punct(c), i, e))
}
