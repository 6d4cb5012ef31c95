//! Diagnostics shared by every reader of user files (G-code, robot programs, job files).
//!
//! A [`Diagnostic`] names `file:line:column`, carries the offending line and says what is wrong
//! and what was expected; it prints like rustc:
//!
//! ```text
//! part.nc:12:8: error: expected a number after 'Y'
//!    |
//! 12 | G1 X10 Y?
//!    |        ^ expected a number after 'Y'
//! ```
//!
//! Readers collect all problems of a file into [`Diagnostics`] instead of stopping at the first.
//! Readers that only have byte offsets (e.g. `toml` errors) use [`locate`] to get line and column.

use std::fmt;

/// How bad a diagnostic is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Severity {
    /// The file cannot be used as written.
    Error,
    /// The file is used, but something was ignored or assumed.
    Warning,
}

impl fmt::Display for Severity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Severity::Error => "error",
            Severity::Warning => "warning",
        })
    }
}

/// Longest `line_text` kept in a diagnostic, in chars; longer lines are cut (and marked with
/// `…`) so that a garbage file with one huge line cannot make every diagnostic huge.
pub const MAX_LINE_TEXT_CHARS: usize = 1000;

/// One problem found in a user file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Diagnostic {
    /// File name as given by the caller (shown as is).
    pub file: String,
    /// 1-based line; 0 when the problem has no place in the file (e.g. an invalid option).
    pub line: usize,
    /// 1-based column in chars (not bytes); 0 when unknown.
    pub column: usize,
    /// The offending line without its line end (cut to [`MAX_LINE_TEXT_CHARS`]).
    pub line_text: String,
    /// What is wrong and what was expected.
    pub message: String,
    /// Error or warning.
    pub severity: Severity,
}

impl Diagnostic {
    /// A diagnostic at `line:column` of `line_text` (the line is cut to
    /// [`MAX_LINE_TEXT_CHARS`] and a trailing `\r` removed).
    pub fn new(
        severity: Severity,
        file: &str,
        line: usize,
        column: usize,
        line_text: &str,
        message: impl Into<String>,
    ) -> Self {
        Diagnostic {
            file: file.to_owned(),
            line,
            column,
            line_text: clip_line(line_text),
            message: message.into(),
            severity,
        }
    }

    /// An error at `line:column`.
    pub fn error(file: &str, line: usize, column: usize, line_text: &str, message: impl Into<String>) -> Self {
        Self::new(Severity::Error, file, line, column, line_text, message)
    }

    /// A warning at `line:column`.
    pub fn warning(file: &str, line: usize, column: usize, line_text: &str, message: impl Into<String>) -> Self {
        Self::new(Severity::Warning, file, line, column, line_text, message)
    }

    /// A diagnostic at a byte offset of the whole file `text` (see [`locate`]).
    pub fn at_offset(
        severity: Severity,
        file: &str,
        text: &str,
        byte_offset: usize,
        message: impl Into<String>,
    ) -> Self {
        let (line, column, line_text) = locate(text, byte_offset);
        Self::new(severity, file, line, column, &line_text, message)
    }

    /// Whether this is an error.
    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }
}

fn clip_line(text: &str) -> String {
    let text = text.strip_suffix('\r').unwrap_or(text);
    match text.char_indices().nth(MAX_LINE_TEXT_CHARS) {
        None => text.to_owned(),
        Some((cut, _)) => {
            let mut s = String::with_capacity(cut + 3);
            s.push_str(&text[..cut]);
            s.push('…');
            s
        }
    }
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line == 0 {
            return write!(f, "{}: {}: {}", self.file, self.severity, self.message);
        }
        if self.column == 0 {
            write!(f, "{}:{}: {}: {}", self.file, self.line, self.severity, self.message)?;
        } else {
            write!(f, "{}:{}:{}: {}: {}", self.file, self.line, self.column, self.severity, self.message)?;
        }
        let number = self.line.to_string();
        let gutter = number.len();
        write!(f, "\n{:>gutter$} |\n{number:>gutter$} | {}", "", self.line_text)?;
        if self.column > 0 {
            // Keep tabs so that the caret lines up with the text in a terminal.
            // A column past the end of the (possibly clipped) text puts the caret just after it.
            let column = self.column.min(self.line_text.chars().count() + 1);
            let mut pad = String::with_capacity(column);
            let mut chars = self.line_text.chars();
            for _ in 1..column {
                pad.push(if chars.next() == Some('\t') { '\t' } else { ' ' });
            }
            write!(f, "\n{:>gutter$} | {pad}^ {}", "", self.message)?;
        }
        Ok(())
    }
}

/// All diagnostics of one read (errors, possibly with warnings).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Diagnostics(pub Vec<Diagnostic>);

impl Diagnostics {
    /// Number of errors (warnings not counted).
    pub fn error_count(&self) -> usize {
        self.0.iter().filter(|d| d.is_error()).count()
    }

    /// Number of warnings.
    pub fn warning_count(&self) -> usize {
        self.0.len() - self.error_count()
    }

    /// Whether there is any error.
    pub fn has_errors(&self) -> bool {
        self.0.iter().any(Diagnostic::is_error)
    }
}

fn plural(n: usize, word: &str) -> String {
    if n == 1 { format!("1 {word}") } else { format!("{n} {word}s") }
}

impl fmt::Display for Diagnostics {
    /// Every diagnostic as a block, blank lines between, then `N errors` (and `M warnings` if any).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for d in &self.0 {
            writeln!(f, "{d}\n")?;
        }
        let (errors, warnings) = (self.error_count(), self.warning_count());
        write!(f, "{}", plural(errors, "error"))?;
        if warnings > 0 {
            write!(f, ", {}", plural(warnings, "warning"))?;
        }
        Ok(())
    }
}

impl std::error::Error for Diagnostics {}

/// Line (1-based), column (1-based, in chars) and text (without line end) of the line holding
/// `byte_offset` in `text`. Offsets past the end point just after the last char; an offset inside
/// a multi-byte char counts as that char. Lines end at `\n`; a `\r` just before the `\n` is
/// not part of the line text.
pub fn locate(text: &str, byte_offset: usize) -> (usize, usize, String) {
    let mut offset = byte_offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text.as_bytes()[..offset];
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let start = before.iter().rposition(|&b| b == b'\n').map_or(0, |p| p + 1);
    let end = text[offset..].find('\n').map_or(text.len(), |p| offset + p);
    let column = text[start..offset].chars().count() + 1;
    let line_text = text[start..end].strip_suffix('\r').unwrap_or(&text[start..end]);
    (line, column, line_text.to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_is_rustc_like() {
        let d = Diagnostic::error("part.nc", 12, 8, "G1 X10 Y?\r", "expected a number after 'Y'");
        assert_eq!(d.line_text, "G1 X10 Y?");
        assert_eq!(
            d.to_string(),
            "part.nc:12:8: error: expected a number after 'Y'\n   |\n12 | G1 X10 Y?\n   |        ^ expected a number after 'Y'"
        );
    }

    #[test]
    fn caret_follows_tabs() {
        let d = Diagnostic::warning("a", 1, 3, "\tG?", "m");
        assert!(d.to_string().ends_with("\n  | \t ^ m"), "{d}");
    }

    #[test]
    fn diagnostics_summary() {
        let e = Diagnostic::error("f", 1, 1, "x", "bad");
        let w = Diagnostic::warning("f", 2, 1, "y", "odd");
        let all = Diagnostics(vec![e.clone(), e, w]);
        let s = all.to_string();
        assert!(s.ends_with("\n\n2 errors, 1 warning"), "{s}");
        assert_eq!(s.matches("f:1:1: error: bad").count(), 2);
        assert_eq!(Diagnostics(vec![]).to_string(), "0 errors");
    }

    #[test]
    fn locate_lines_and_chars() {
        let text = "ab\r\nçd = ?\nlast";
        assert_eq!(locate(text, 0), (1, 1, "ab".to_owned()));
        let q = text.find('?').unwrap_or(0);
        assert_eq!(locate(text, q), (2, 6, "çd = ?".to_owned()));
        // inside the 2-byte 'ç' counts as that char
        assert_eq!(locate(text, 5), (2, 1, "çd = ?".to_owned()));
        assert_eq!(locate(text, 10_000), (3, 5, "last".to_owned()));
        assert_eq!(locate("", 3), (1, 1, String::new()));
    }

    #[test]
    fn long_lines_are_clipped() {
        let long = "x".repeat(5000);
        let d = Diagnostic::error("f", 1, 4000, &long, "m");
        assert_eq!(d.line_text.chars().count(), MAX_LINE_TEXT_CHARS + 1);
        let s = d.to_string();
        assert!(s.len() < 2500, "{}", s.len());
    }
}
