//! ISO G-code lexer: one line to address [`Word`]s (letter, number, byte [`Span`]); comments,
//! `%` lines and block delete are skipped here, malformed text is reported with its span
//! ([`LexIssue`]). Also the fast decimal parser shared with the APT CLDATA reader.

use crate::diagnostics::Severity;

/// Most lexer problems reported for one line (the rest of the line is skipped).
const MAX_ISSUES_PER_LINE: usize = 5;

/// Byte range `start..end` in a line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Span {
    /// First byte.
    pub start: usize,
    /// One past the last byte.
    pub end: usize,
}

impl Span {
    fn new(start: usize, end: usize) -> Self {
        Span { start, end }
    }
}

/// One address word, e.g. `X -10.5` or `g01`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Word {
    /// Address letter, upper case ASCII.
    pub letter: u8,
    /// The number (finite; sign applied).
    pub value: f64,
    /// Bytes of the line from the letter to the last digit.
    pub span: Span,
}

/// A problem found by [`lex_line`].
#[derive(Debug, Clone, PartialEq)]
pub struct LexIssue {
    /// Error or warning.
    pub severity: Severity,
    /// Where in the line.
    pub span: Span,
    /// What is wrong and what was expected.
    pub message: String,
}

/// Powers of ten exactly representable as f64.
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21,
    1e22,
];

/// Digits with at most one `.` (no sign, no exponent) as f64, the same value `str::parse`
/// gives: with at most 15 significant digits and 22 decimals the integer mantissa and the power
/// of ten are exact and one division rounds correctly (Clinger's fast path); else `parse`.
pub(crate) fn parse_decimal(s: &str) -> Option<f64> {
    let (mut mantissa, mut significant, mut decimals, mut dot) = (0u64, 0u32, 0usize, false);
    for &c in s.as_bytes() {
        match c {
            b'0'..=b'9' => {
                if mantissa > 0 || c != b'0' {
                    significant += 1;
                    if significant > 15 {
                        return s.parse().ok();
                    }
                }
                mantissa = mantissa * 10 + u64::from(c - b'0');
                if dot {
                    decimals += 1;
                }
            }
            b'.' if !dot => dot = true,
            _ => return s.parse().ok(),
        }
    }
    match POW10.get(decimals) {
        Some(p) if s.len() > usize::from(dot) => Some(mantissa as f64 / p),
        _ => s.parse().ok(),
    }
}

pub(super) fn is_blank(c: u8) -> bool {
    matches!(c, b' ' | b'\t' | b'\r' | 0x0b | 0x0c)
}

fn skip_blanks(b: &[u8], mut i: usize) -> usize {
    while i < b.len() && is_blank(b[i]) {
        i += 1;
    }
    i
}

fn expression_message(c: u8) -> String {
    format!("parameters and expressions ('{}') are not supported by this reader: expected plain numbers", c as char)
}

fn issue(issues: &mut Vec<LexIssue>, severity: Severity, start: usize, end: usize, message: String) {
    issues.push(LexIssue { severity, span: Span::new(start, end), message });
}

/// Split one line (without its `\n`) into words, replacing the contents of `words` and `issues`.
/// Comments, a leading `%` (the whole line) and a leading block delete `/` or `/n` are skipped.
/// A malformed word is reported and dropped; lexing goes on after it.
pub fn lex_line(line: &str, words: &mut Vec<Word>, issues: &mut Vec<LexIssue>) {
    words.clear();
    issues.clear();
    let b = line.as_bytes();
    let mut i = 0;
    let mut at_start = true; // nothing but blanks (and a block delete) so far
    let mut after_word = false; // the previous token was a word (for "two numbers")
    while i < b.len() {
        if issues.len() >= MAX_ISSUES_PER_LINE {
            break;
        }
        let c = b[i];
        if is_blank(c) {
            i += 1;
            continue;
        }
        match c {
            b'(' => {
                after_word = false;
                match b[i + 1..].iter().position(|&x| x == b')') {
                    Some(p) => i += p + 2,
                    None => {
                        let msg = "comment is not closed: expected ')' before the end of the line (the rest of the line is taken as comment)";
                        issue(issues, Severity::Warning, i, b.len(), msg.to_owned());
                        break;
                    }
                }
            }
            b';' => break,
            b'%' if at_start => break,
            b'/' if at_start => {
                i += 1;
                if i < b.len() && b[i].is_ascii_digit() {
                    i += 1;
                }
            }
            _ if c.is_ascii_alphabetic() => {
                at_start = false;
                let start = i;
                let letter = c.to_ascii_uppercase();
                let mut j = skip_blanks(b, i + 1);
                let mut negative = false;
                let mut signed = false;
                if j < b.len() && (b[j] == b'+' || b[j] == b'-') {
                    negative = b[j] == b'-';
                    signed = true;
                    j = skip_blanks(b, j + 1);
                }
                let digits_start = j;
                let (mut digits, mut dot) = (0usize, false);
                while j < b.len() {
                    match b[j] {
                        b'0'..=b'9' => digits += 1,
                        b'.' if !dot => dot = true,
                        _ => break,
                    }
                    j += 1;
                }
                let letter_ch = letter as char;
                if digits == 0 && j < b.len() && matches!(b[j], b'#' | b'[' | b'<') {
                    issue(issues, Severity::Error, j, j + 1, expression_message(b[j]));
                    break;
                }
                if digits == 0 {
                    let msg = if signed {
                        format!("expected digits after the sign of '{letter_ch}'")
                    } else {
                        format!("expected a number after '{letter_ch}'")
                    };
                    issue(issues, Severity::Error, start, start + 1, msg);
                    // Skip the junk up to the next blank, letter or comment.
                    while j < b.len() && !is_blank(b[j]) && !b[j].is_ascii_alphabetic() && b[j] != b'(' && b[j] != b';' {
                        j += 1;
                    }
                    i = j;
                    after_word = false;
                    continue;
                }
                let exponent = j + 1 < b.len()
                    && (b[j] == b'e' || b[j] == b'E')
                    && (b[j + 1].is_ascii_digit() || b[j + 1] == b'+' || b[j + 1] == b'-');
                if j < b.len() && (matches!(b[j], b'.' | b'+' | b'-') || exponent) {
                    let mut k = j;
                    while k < b.len() && matches!(b[k], b'0'..=b'9' | b'.' | b'+' | b'-' | b'e' | b'E') {
                        k += 1;
                    }
                    let msg = format!(
                        "malformed number '{}' after '{letter_ch}': expected digits with at most one '.' (no exponent)",
                        &line[digits_start..k]
                    );
                    issue(issues, Severity::Error, start, k, msg);
                    i = k;
                    after_word = false;
                    continue;
                }
                if !signed && skip_blanks(b, j) < b.len() && b[skip_blanks(b, j)] == b'=' {
                    // Siemens-style extended address (A3=, X=...): not ISO.
                    let mut k = skip_blanks(b, skip_blanks(b, j) + 1);
                    while k < b.len() && !is_blank(b[k]) && b[k] != b'(' && b[k] != b';' {
                        k += 1;
                    }
                    let msg = format!(
                        "extended address '{}=' (Siemens style) is not supported: expected an address letter followed by a number (tool vectors as G43.5 I J K)",
                        &line[start..j]
                    );
                    issue(issues, Severity::Error, start, k, msg);
                    i = k;
                    after_word = false;
                    continue;
                }
                match parse_decimal(&line[digits_start..j]) {
                    Some(v) if v.is_finite() => {
                        let value = if negative { -v } else { v };
                        words.push(Word { letter, value, span: Span::new(start, j) });
                        after_word = true;
                    }
                    _ => {
                        let msg = format!("number after '{letter_ch}' is out of range: expected a finite number");
                        issue(issues, Severity::Error, start, j, msg);
                        after_word = false;
                    }
                }
                i = j;
            }
            b'0'..=b'9' | b'.' | b'+' | b'-' => {
                at_start = false;
                let mut k = i + 1;
                while k < b.len() && matches!(b[k], b'0'..=b'9' | b'.') {
                    k += 1;
                }
                let number = &line[i..k];
                let msg = match words.last() {
                    Some(w) if after_word => format!(
                        "two numbers after '{}' ('{}' and '{number}'): expected one number per letter",
                        w.letter as char,
                        &line[w.span.start + 1..w.span.end].trim_start()
                    ),
                    _ => format!("number '{number}' without an address letter: expected a letter such as X or G before it"),
                };
                issue(issues, Severity::Error, i, k, msg);
                after_word = false;
                i = k;
            }
            b'#' | b'[' | b'<' => {
                issue(issues, Severity::Error, i, i + 1, expression_message(c));
                break;
            }
            _ => {
                at_start = false;
                let ch = line.get(i..).and_then(|s| s.chars().next()).unwrap_or('\u{fffd}');
                let len = ch.len_utf8().max(1);
                let msg = format!(
                    "unexpected character '{}': expected an address letter, a comment or the end of the line",
                    ch.escape_debug()
                );
                issue(issues, Severity::Error, i, i + len, msg);
                after_word = false;
                i += len;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_decimal_parse_equals_std() {
        for t in [
            "0",
            "0.",
            ".5",
            "12.345",
            "-0",
            "000000000000000000000001.5",
            "123456789012345",
            "1234567890123456",
            "0.0000000000000000000001",
            "0.00000000000000000000001",
            "99999999999999.9",
            "1.0000000000000002",
            "7.",
            ".",
        ] {
            let want = t.parse::<f64>().ok();
            assert_eq!(parse_decimal(t).map(f64::to_bits), want.map(f64::to_bits), "{t}");
        }
        let mut x = 0x1234_5678_9abc_def0u64;
        for _ in 0..20_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let t = format!("{}.{:0w$}", x % 100_000, (x >> 20) % 1_000_000, w = (x % 7) as usize);
            assert_eq!(parse_decimal(&t).map(f64::to_bits), t.parse::<f64>().ok().map(f64::to_bits), "{t}");
        }
    }

    #[test]
    fn lexer_spans() {
        let (mut w, mut i) = (Vec::new(), Vec::new());
        lex_line("n5 G 01x-.5 ( c ) Y+ 3 Zé", &mut w, &mut i);
        let got: Vec<_> = w.iter().map(|w| (w.letter as char, w.value, w.span.start, w.span.end)).collect();
        assert_eq!(got, [('N', 5.0, 0, 2), ('G', 1.0, 3, 7), ('X', -0.5, 7, 11), ('Y', 3.0, 18, 22)]);
        assert_eq!(i.len(), 1);
        assert_eq!(i[0].span, Span::new(23, 24));
        lex_line("%anything", &mut w, &mut i);
        assert!(w.is_empty() && i.is_empty());
        lex_line("G1 (open", &mut w, &mut i);
        assert_eq!((w.len(), i[0].severity), (1, Severity::Warning));
    }
}
