//! The bytes of a program file and its text: UTF-8 where the file is valid UTF-8, else
//! ISO 8859-1 (Latin-1), which maps every byte to the one char of the same value and back.
//!
//! Controllers and CAM posts write 8-bit code pages (Windows-1252 on KUKA, Latin-1 comments
//! such as `(Fräsen)` from German CAM posts, Shift-JIS on some Fanuc pendants). Reading such a
//! file as Latin-1 keeps every byte: bytes 0x80-0x9F (the Windows-1252 letters) become the C1
//! chars U+0080-U+009F, and writing back gives the same bytes. Nothing is ever replaced by
//! U+FFFD: a char an edit adds that the encoding cannot hold is an error naming the file, line
//! and column (see docs/nc-formats.md, "Bytes and encodings").

use crate::diagnostics::Diagnostic;

/// How the bytes of a program's files map to their text.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default)]
pub enum TextEncoding {
    /// Every file is valid UTF-8 (also the text given as strings, e.g. by the Python plugin).
    #[default]
    Utf8,
    /// At least one file is not valid UTF-8: every file is read byte by byte as ISO 8859-1.
    Latin1,
}

impl TextEncoding {
    /// The encoding that reads every one of `files` without loss: UTF-8 if all are valid
    /// UTF-8, else Latin-1.
    pub fn of<'a>(files: impl IntoIterator<Item = &'a [u8]>) -> TextEncoding {
        if files.into_iter().all(|b| std::str::from_utf8(b).is_ok()) { TextEncoding::Utf8 } else { TextEncoding::Latin1 }
    }

    /// The text of `bytes` in this encoding (lossless: [`encode`](Self::encode) gives `bytes`
    /// back). Bytes that are not valid UTF-8 under [`TextEncoding::Utf8`] are read as Latin-1.
    pub fn decode(self, bytes: &[u8]) -> String {
        match (self, std::str::from_utf8(bytes)) {
            (TextEncoding::Utf8, Ok(s)) => s.to_owned(),
            _ => bytes.iter().map(|&b| char::from(b)).collect(),
        }
    }

    /// The bytes of `text` (the file `file`) in this encoding; a char Latin-1 cannot hold
    /// (above U+00FF) is an error at its line and column.
    pub fn encode(self, file: &str, text: &str) -> Result<Vec<u8>, Diagnostic> {
        match self {
            TextEncoding::Utf8 => Ok(text.as_bytes().to_vec()),
            TextEncoding::Latin1 => {
                let mut out = Vec::with_capacity(text.len());
                for (i, c) in text.char_indices() {
                    match u8::try_from(u32::from(c)) {
                        Ok(b) => out.push(b),
                        Err(_) => {
                            return Err(Diagnostic::at_offset(
                                crate::diagnostics::Severity::Error,
                                file,
                                text,
                                i,
                                format!(
                                    "'{c}' (U+{:04X}) cannot be written in this file's 8-bit encoding (read byte for byte as ISO 8859-1): expected chars up to U+00FF",
                                    u32::from(c)
                                ),
                            ));
                        }
                    }
                }
                Ok(out)
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn every_byte_value_round_trips() {
        let all: Vec<u8> = (0..=255u8).chain([b'\n', 0xE4, 0x80, 0x9F]).collect();
        let e = TextEncoding::of([all.as_slice()]);
        assert_eq!(e, TextEncoding::Latin1);
        let text = e.decode(&all);
        assert_eq!(text.chars().count(), all.len(), "one char per byte");
        assert!(!text.contains('\u{FFFD}'));
        assert_eq!(e.encode("a.nc", &text).unwrap(), all);
    }

    #[test]
    fn utf8_files_stay_utf8_and_a_mixed_program_is_read_byte_for_byte() {
        let utf8 = "(Fräsen)\n".as_bytes();
        let latin1 = b"(Fr\xE4sen)\n".as_slice();
        assert_eq!(TextEncoding::of([utf8]), TextEncoding::Utf8);
        assert_eq!(TextEncoding::Utf8.decode(utf8), "(Fräsen)\n");
        let e = TextEncoding::of([utf8, latin1]);
        assert_eq!(e, TextEncoding::Latin1);
        assert_eq!(e.decode(latin1), "(Fräsen)\n");
        for b in [utf8, latin1] {
            assert_eq!(e.encode("a.nc", &e.decode(b)).unwrap(), b);
        }
    }

    #[test]
    fn a_char_latin1_cannot_hold_is_an_error_at_its_place() {
        let d = TextEncoding::Latin1.encode("a.nc", "G1 X1\n(ä €)\n").unwrap_err();
        assert_eq!((d.file.as_str(), d.line, d.column), ("a.nc", 2, 4));
        assert!(d.message.contains("U+20AC"), "{}", d.message);
    }
}
