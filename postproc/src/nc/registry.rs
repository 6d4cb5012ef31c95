//! Which dialect reads a file, and reading a program with the files it calls from disk.
//!
//! By extension: `.jbi` INFORM, `.ls` Fanuc TP, `.cl`/`.cls`/`.apt`/`.cldata` APT CLDATA, and
//! `.nc`/`.ngc`/`.gcode`/`.tap`/`.iso`/`.mpf`/`.cnc` ISO G-code. Called programs are looked up
//! beside the main file ([`read_program`]): INFORM `CALL JOB:NAME` -> `NAME.JBI`, Fanuc
//! `CALL NAME` -> `NAME.LS`, G-code `M98 P<n>` -> `O<n>.<ext>`, ABB RAPID (`.mod`/`.modx`/`.prg`)
//! `name;` -> the folder's module that declares `PROC name`, KUKA KRL `NAME.src` with its
//! `NAME.dat`, the modules it calls (`NAME_1( )` -> `NAME_1.src`) and `$config.dat`. So the pages
//! that `--max-lines-per-page` writes are read back with their main program.

use super::text_encoding::TextEncoding;
use super::{NcDialect, NcOptions, NcProgram, SourceFile};
use crate::diagnostics::{Diagnostic, Diagnostics};
use std::path::{Path, PathBuf};

/// Most files one program may pull in through calls.
const MAX_FILES: usize = 256;

/// The dialect for a path, by extension.
pub fn dialect_for(path: &Path) -> Option<&'static dyn NcDialect> {
    let ext = path.extension()?.to_str()?.to_ascii_lowercase();
    match ext.as_str() {
        "jbi" => Some(&super::inform::Inform),
        "mod" | "modx" | "prg" => Some(&super::rapid::Rapid),
        "src" => Some(&super::krl::Krl),
        "ls" => Some(&super::fanuc_ls::FanucLs),
        "cl" | "cls" | "apt" | "cldata" => Some(&super::apt_cldata::AptCldata),
        "nc" | "ngc" | "gcode" | "tap" | "iso" | "mpf" | "cnc" => Some(&super::gcode_program::Gcode),
        _ => None,
    }
}

/// Error reading a program from disk.
#[derive(Debug)]
pub enum ProgramReadError {
    /// A file could not be read.
    Io(PathBuf, std::io::Error),
    /// The text does not parse.
    Parse(crate::diagnostics::Diagnostics),
    /// No reader for this extension.
    UnknownDialect(PathBuf),
}

impl std::fmt::Display for ProgramReadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ProgramReadError::Io(p, e) => write!(f, "{}: cannot read: {e}", p.display()),
            ProgramReadError::Parse(d) => write!(f, "{d}"),
            ProgramReadError::UnknownDialect(p) => write!(
                f,
                "{}: unknown program type: expected .JBI (INFORM), .LS (Fanuc), .mod/.prg (RAPID), .src (KRL), .nc/.ngc/.tap (G-code), .cl/.cls/.apt (APT CLDATA) or .xlsx (Excel interchange)",
                p.display()
            ),
        }
    }
}
impl std::error::Error for ProgramReadError {}

/// What a file calls that may live in another file of the program's folder.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Callee {
    /// A file by name (INFORM `NAME.JBI`, Fanuc `NAME.LS`, G-code `O<n>` with the main file's
    /// extension, KRL `NAME` as `NAME.src` with its `NAME.dat`).
    File(String),
    /// A RAPID PROC, looked up in the folder's modules by its declaration.
    Proc(String),
}

/// The first word of `l` when it is a parameterless call statement: `Name( )` (KRL) or
/// `Name;` (RAPID), with an optional trailing comment (`;` KRL, `!` RAPID).
fn call_statement(l: &str, krl: bool) -> Option<&str> {
    let end = l.find(|c: char| !(c.is_ascii_alphanumeric() || c == '_')).unwrap_or(l.len());
    let (name, rest) = l.split_at(end);
    if name.is_empty() || name.starts_with(|c: char| c.is_ascii_digit()) {
        return None;
    }
    let rest = rest.trim_start();
    let tail = if krl {
        rest.strip_prefix('(')?.trim_start().strip_prefix(')')?.trim_start()
    } else {
        rest.strip_prefix(';')?.trim_start()
    };
    let comment = if krl { ';' } else { '!' };
    (tail.is_empty() || tail.starts_with(comment)).then_some(name)
}

/// Byte offset of the first case-insensitive match of the ASCII `needle` in `hay`.
fn find_ignore_case(hay: &str, needle: &str) -> Option<usize> {
    let n = needle.len();
    hay.as_bytes().windows(n).position(|w| w.eq_ignore_ascii_case(needle.as_bytes()))
}

/// The word after `needle` (case-insensitive) on line `l`, upper-cased, while `keep` holds.
fn word_after(l: &str, needle: &str, keep: impl Fn(&char) -> bool) -> Option<String> {
    let i = find_ignore_case(l, needle)?;
    let name: String = l[i + needle.len()..].chars().take_while(keep).collect::<String>().to_ascii_uppercase();
    (!name.is_empty()).then_some(name)
}

/// Names of the programs `text` calls, in the dialect of `ext` (no directory). Lines are
/// looked at without allocating unless they hold a call (programs of 100 MB pass here).
fn called_files(ext: &str, text: &str) -> Vec<Callee> {
    let mut out = Vec::new();
    for line in text.lines() {
        let t = line.trim();
        match ext {
            "jbi" => {
                if t.len() > 9
                    && let Some(name) = word_after(t, "CALL JOB:", |c| !c.is_whitespace())
                {
                    out.push(Callee::File(format!("{name}.JBI")));
                }
            }
            "ls" => {
                if t.len() > 5
                    && let Some(name) = word_after(t, "CALL ", |c| c.is_ascii_alphanumeric() || *c == '_')
                {
                    out.push(Callee::File(format!("{name}.LS")));
                }
            }
            "cl" | "cls" | "apt" | "cldata" => {}
            "mod" | "modx" | "prg" | "sys" => {
                if let Some(name) = call_statement(t, false) {
                    let lc = name.to_ascii_lowercase();
                    if !super::rapid::NON_CALL_WORDS.contains(&lc.as_str()) {
                        out.push(Callee::Proc(lc));
                    }
                }
            }
            "src" | "dat" => {
                if let Some(name) = call_statement(t, true) {
                    out.push(Callee::File(name.to_string()));
                }
            }
            _ => {
                if t.contains("98")
                    && let Some(i) = find_ignore_case(t, "M98")
                    && let Some(p) = t[i + 3..].trim_start().strip_prefix(['P', 'p'])
                {
                    let n: String = p.trim_start().chars().take_while(char::is_ascii_digit).collect();
                    if !n.is_empty() {
                        out.push(Callee::File(format!("O{n}")));
                    }
                }
            }
        }
    }
    out
}

/// The lower-case names of the PROCs a RAPID module declares (`[LOCAL] PROC name(`).
fn rapid_procs(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for line in text.lines() {
        let mut words = line.split_whitespace();
        let mut w = words.next();
        if w.is_some_and(|w| w.eq_ignore_ascii_case("LOCAL")) {
            w = words.next();
        }
        if !w.is_some_and(|w| w.eq_ignore_ascii_case("PROC")) {
            continue;
        }
        if let Some(rest) = words.next() {
            let name: String = rest.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
            if !name.is_empty() {
                out.push(name.to_ascii_lowercase());
            }
        }
    }
    out
}

/// The files of a folder by lower-case name, listed once.
struct Folder {
    dir: PathBuf,
    files: Option<std::collections::BTreeMap<String, PathBuf>>,
}

impl Folder {
    fn new(dir: PathBuf) -> Self {
        Folder { dir, files: None }
    }

    fn listing(&mut self) -> &std::collections::BTreeMap<String, PathBuf> {
        let dir = &self.dir;
        self.files.get_or_insert_with(|| {
            let mut m = std::collections::BTreeMap::new();
            let read = std::fs::read_dir(if dir.as_os_str().is_empty() { Path::new(".") } else { dir.as_path() });
            for e in read.into_iter().flatten().flatten() {
                let p = e.path();
                if p.is_file() {
                    if let Some(n) = p.file_name().and_then(|n| n.to_str()) {
                        m.entry(n.to_ascii_lowercase()).or_insert_with(|| dir.join(n));
                    }
                }
            }
            m
        })
    }

    /// `name` in the folder, any case (a name without extension takes `ext`).
    fn find(&mut self, name: &str, ext: &str) -> Option<PathBuf> {
        let file = if name.contains('.') { name.to_ascii_lowercase() } else { format!("{name}.{ext}").to_ascii_lowercase() };
        self.listing().get(&file).cloned()
    }

    /// The folder's RAPID modules (by extension), in name order.
    fn rapid_modules(&mut self) -> Vec<PathBuf> {
        self.listing()
            .iter()
            .filter(|(n, _)| [".mod", ".modx", ".prg", ".sys"].iter().any(|e| n.ends_with(e)))
            .map(|(_, p)| p.clone())
            .collect()
    }
}

/// The text of the file at `p` and the encoding it was read in (UTF-8, else Latin-1 byte for
/// byte: [`TextEncoding`]).
fn read_text(p: &Path) -> Result<(String, TextEncoding), ProgramReadError> {
    let bytes = std::fs::read(p).map_err(|e| ProgramReadError::Io(p.to_path_buf(), e))?;
    let encoding = TextEncoding::of([bytes.as_slice()]);
    Ok((encoding.decode(&bytes), encoding))
}

/// Read the program at `path` and the files it calls from its folder, and parse it.
///
/// Followed: INFORM `CALL JOB:NAME` -> `NAME.JBI`, Fanuc `CALL NAME` -> `NAME.LS`, G-code
/// `M98 P<n>` -> `O<n>.<ext>`, KRL `NAME( )` -> `NAME.src` with its `NAME.dat` (the `.dat` of
/// the main `.src` too, and the controller's `$config.dat`: [`NcOptions::krl_config_dat`], else
/// the one in the folder), RAPID `name;` of a PROC the files read so far do not declare -> the
/// module of the folder that declares it. File names match in any case. A callee that is not
/// found is left to the dialect's reader, which reports the call (file:line:col and the name).
/// Bytes that are not UTF-8 are kept ([`TextEncoding`]); an empty main file (or one of blanks
/// only) and a program without any motion are errors.
pub fn read_program(path: &Path, options: &NcOptions) -> Result<NcProgram, ProgramReadError> {
    let dialect = dialect_for(path).ok_or_else(|| ProgramReadError::UnknownDialect(path.to_path_buf()))?;
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or_default().to_ascii_lowercase();
    let mut folder = Folder::new(path.parent().map(Path::to_path_buf).unwrap_or_default());
    let krl = ext == "src";
    let rapid = matches!(ext.as_str(), "mod" | "modx" | "prg");
    let mut files: Vec<SourceFile> = Vec::new();
    let mut queue = vec![path.to_path_buf()];
    let mut seen = std::collections::HashSet::new();
    let mut wanted_procs: Vec<String> = Vec::new();
    let mut declared_procs = std::collections::HashSet::new();
    // RAPID: the folder's other modules and the PROCs each declares (listed when first needed)
    let mut modules: Option<Vec<(PathBuf, Vec<String>)>> = None;
    let mut encoding = TextEncoding::Utf8;
    let mut read_as = Vec::new();
    loop {
        while let Some(p) = queue.pop() {
            let key = p.canonicalize().unwrap_or_else(|_| p.clone());
            if !seen.insert(key) || files.len() >= MAX_FILES {
                continue;
            }
            let (text, file_encoding) = read_text(&p)?;
            encoding = encoding.max(file_encoding);
            read_as.push(file_encoding);
            let file_ext = p.extension().and_then(|e| e.to_str()).unwrap_or_default().to_ascii_lowercase();
            for callee in called_files(if krl { "src" } else { &ext }, &text) {
                match callee {
                    Callee::File(name) => {
                        if let Some(q) = folder.find(&name, if krl { "src" } else { &ext }) {
                            queue.push(q);
                        }
                    }
                    Callee::Proc(name) => wanted_procs.push(name),
                }
            }
            if krl && file_ext == "src" {
                // KRL: a .src is followed by its .dat
                if let Some(dat) =
                    p.file_stem().and_then(|s| s.to_str()).and_then(|stem| folder.find(&format!("{stem}.dat"), "dat"))
                {
                    queue.push(dat);
                }
            }
            if rapid {
                declared_procs.extend(rapid_procs(&text));
            }
            let name = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            files.push(SourceFile { name: if files.is_empty() { p.display().to_string() } else { name }, path: Some(p), text });
        }
        // RAPID: the modules of the folder that declare PROCs called but not yet read (pages)
        wanted_procs.retain(|n| !declared_procs.contains(n));
        if wanted_procs.is_empty() {
            break;
        }
        let index = modules.get_or_insert_with(|| {
            let mut m = Vec::new();
            for f in folder.rapid_modules() {
                if !seen.contains(&f.canonicalize().unwrap_or_else(|_| f.clone())) {
                    let procs = read_text(&f).map(|(t, _)| rapid_procs(&t)).unwrap_or_default();
                    m.push((f, procs));
                }
            }
            m
        });
        for name in std::mem::take(&mut wanted_procs) {
            if let Some(i) = index.iter().position(|(_, procs)| procs.contains(&name)) {
                queue.push(index.swap_remove(i).0);
            }
        }
        if queue.is_empty() {
            break;
        }
    }
    if krl {
        let config = match &options.krl_config_dat {
            Some(c) => Some(c.clone()),
            None => folder.find("$config.dat", "dat"),
        };
        if let Some(c) = config {
            let key = c.canonicalize().unwrap_or_else(|_| c.clone());
            if seen.insert(key) {
                let (text, file_encoding) = read_text(&c)?;
                encoding = encoding.max(file_encoding);
                read_as.push(file_encoding);
                let name = c.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                files.push(SourceFile { name, path: Some(c), text });
            }
        }
    }
    if let Some(f) = files.first().filter(|f| f.text.trim_start_matches('\u{feff}').trim().is_empty()) {
        let what = if f.text.is_empty() { "the file is empty (0 bytes)" } else { "the file holds only blanks and line ends" };
        return Err(ProgramReadError::Parse(Diagnostics(vec![Diagnostic::error(
            &f.name,
            1,
            1,
            "",
            format!("{what}: expected a program with at least one motion (a truncated transfer?)"),
        )])));
    }
    if encoding == TextEncoding::Latin1 {
        // One encoding per program: a UTF-8 file's bytes are its text's bytes, read again
        // byte for byte (lossless, and written back the same).
        for (f, _) in files.iter_mut().zip(&read_as).filter(|(f, e)| **e == TextEncoding::Utf8 && !f.text.is_ascii()) {
            f.text = encoding.decode(f.text.as_bytes());
        }
    }
    let main = files.first().map(|f| f.name.clone()).unwrap_or_default();
    let mut program = dialect.parse(files, options).map_err(ProgramReadError::Parse)?;
    program.encoding = encoding;
    if program.motions.is_empty() {
        return Err(ProgramReadError::Parse(Diagnostics(vec![Diagnostic::error(
            &main,
            0,
            0,
            "",
            "no motion: the program is empty or holds only comments and settings: expected at least one motion statement",
        )])));
    }
    Ok(program)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn dialects_by_extension_and_calls() {
        assert!(dialect_for(Path::new("A.JBI")).is_some());
        assert!(dialect_for(Path::new("a.ls")).is_some());
        assert!(dialect_for(Path::new("part.cls")).is_some());
        assert!(dialect_for(Path::new("part.ngc")).is_some());
        assert!(dialect_for(Path::new("PocketMill.mod")).is_some());
        assert!(dialect_for(Path::new("POCKET_MILL.src")).is_some());
        assert!(dialect_for(Path::new("part.docx")).is_none());
        let files = |v: &[&str]| v.iter().map(|n| Callee::File((*n).to_string())).collect::<Vec<_>>();
        assert_eq!(
            called_files("jbi", "NOP\r\nCALL JOB:ROUGH\r\nCALL JOB:FINISH IF IN#(1)=ON\r\nEND\r\n"),
            files(&["ROUGH.JBI", "FINISH.JBI"])
        );
        assert_eq!(called_files("ls", "  3:  CALL TOOL_CHECK ;"), files(&["TOOL_CHECK.LS"]));
        assert_eq!(called_files("nc", "N10 M98 P4001 L2"), files(&["O4001"]));
        assert_eq!(
            called_files("src", "DEF A( )\n  PTP HOME\n  A_1( )\n  A_2 ( ) ; page 2\n  BAS(#INITMOV,0 )\nEND\n"),
            files(&["A_1", "A_2"])
        );
        assert_eq!(
            called_files("mod", "PROC main()\n  main_1;\n  Stop;\n  MoveL p1, v100, z1, tool0;\n  Main_2; ! page\nENDPROC\n"),
            [Callee::Proc("main_1".into()), Callee::Proc("main_2".into())]
        );
        assert_eq!(rapid_procs("MODULE M\n  LOCAL PROC main_1()\n  PROC Other ()\nENDMODULE\n"), ["main_1", "other"]);
    }

    #[test]
    fn samples_with_called_files_read_from_disk() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../samples");
        let opts = NcOptions { inform_pulses_per_degree: Some([1000.0; 6]), ..NcOptions::default() };
        let main = read_program(&root.join("inform/MAIN.JBI"), &opts).unwrap();
        assert_eq!(main.files.len(), 3, "MAIN calls ROUGH and FINISH");
        assert!(!main.motions.is_empty());
        let fanuc = read_program(&root.join("fanuc/DRILL_MAIN.LS"), &opts).unwrap();
        assert_eq!(fanuc.files.len(), 2);
        let g = read_program(&root.join("gcode/pocket-main.nc"), &opts).unwrap();
        assert_eq!(g.files.len(), 2);
        assert!(matches!(read_program(&root.join("gcode/missing.nc"), &opts), Err(ProgramReadError::Io(..))));
    }
}
