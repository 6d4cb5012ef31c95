//! Atomic file output: write to a temporary file beside the target, flush and fsync it, then
//! rename it over the target. A reader (or a CAM post that waits for the file) never sees a
//! half-written file, and a failed write leaves the previous file untouched.
//!
//! Also holds [`OutputError`], the error of every writer in this crate's output modules.

use std::fmt;
use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use rust_xlsxwriter::{DocProperties, ExcelDateTime, Workbook, XlsxError};

/// Distinguishes temp files of several writes of the same target from one process.
static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// How many temp-file names are tried before giving up (a stale temp of a crashed process with
/// the same pid may already exist).
const TEMP_ATTEMPTS: u32 = 16;

/// Error of an output writer: the path that could not be written and why.
#[derive(Debug)]
pub struct OutputError {
    /// The file that was being written.
    pub path: PathBuf,
    /// What went wrong.
    pub cause: OutputCause,
}

/// Cause of an [`OutputError`].
#[derive(Debug)]
pub enum OutputCause {
    /// File system error (creating, writing, syncing or renaming).
    Io(io::Error),
    /// The workbook could not be built or serialized.
    Xlsx(XlsxError),
    /// The data to write is inconsistent (e.g. columns of different lengths).
    Invalid(String),
}

impl OutputError {
    /// Error for `path` from an I/O error.
    pub fn io(path: &Path, err: io::Error) -> Self {
        Self { path: path.to_path_buf(), cause: OutputCause::Io(err) }
    }
    /// Error for `path` from a workbook error.
    pub fn xlsx(path: &Path, err: XlsxError) -> Self {
        Self { path: path.to_path_buf(), cause: OutputCause::Xlsx(err) }
    }
    /// Error for `path` about invalid input data.
    pub fn invalid(path: &Path, message: impl Into<String>) -> Self {
        Self { path: path.to_path_buf(), cause: OutputCause::Invalid(message.into()) }
    }
}

impl fmt::Display for OutputCause {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            OutputCause::Io(e) => write!(f, "{e}"),
            OutputCause::Xlsx(e) => write!(f, "workbook error: {e}"),
            OutputCause::Invalid(m) => write!(f, "{m}"),
        }
    }
}

impl fmt::Display for OutputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "cannot write {}: {}", self.path.display(), self.cause)
    }
}

impl std::error::Error for OutputError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.cause {
            OutputCause::Io(e) => Some(e),
            OutputCause::Xlsx(e) => Some(e),
            OutputCause::Invalid(_) => None,
        }
    }
}

/// Directory that holds `path` ("." for a bare file name).
fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Creates a new temp file `.{file}.tmp-{pid}-{n}` beside `path`.
fn create_temp(path: &Path) -> io::Result<(PathBuf, File)> {
    let name = path.file_name().ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "the path has no file name"))?;
    let dir = parent_dir(path);
    let pid = std::process::id();
    let mut last_err = None;
    for _ in 0..TEMP_ATTEMPTS {
        let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
        let temp = dir.join(format!(".{}.tmp-{pid}-{n}", name.to_string_lossy()));
        match OpenOptions::new().write(true).create_new(true).open(&temp) {
            Ok(file) => return Ok((temp, file)),
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => last_err = Some(e),
            Err(e) => return Err(e),
        }
    }
    Err(last_err.unwrap_or_else(|| io::Error::other("cannot create a temporary file")))
}

/// Best-effort fsync of the directory so that the rename itself is durable (Unix only; opening
/// a directory fails on Windows, which is ignored).
fn sync_dir(dir: &Path) {
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
}

/// A temp file beside `path` filled by `write`, flushed, given the permissions and (Unix) owner
/// and group of `like` if any, and fsynced; removed on error. An owner that cannot be kept
/// (changing it needs privileges) is an error.
fn write_temp(
    path: &Path,
    like: Option<&fs::Metadata>,
    write: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>,
) -> io::Result<PathBuf> {
    let (temp, file) = create_temp(path)?;
    let result = (|| {
        let mut w = BufWriter::new(file);
        write(&mut w)?;
        w.flush()?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        if let Some(like) = like {
            keep_owner(&file, &temp, like)?;
            file.set_permissions(like.permissions())?;
        }
        file.sync_all()
    })();
    match result {
        Ok(()) => Ok(temp),
        Err(e) => {
            let _ = fs::remove_file(&temp);
            Err(e)
        }
    }
}

/// Writes `path` atomically: `write` fills a buffered temp file in the same directory, which is
/// then flushed, fsynced and renamed over `path`. On any error (from `write` or the file system)
/// the temp file is removed and `path` is left as it was.
pub fn write_atomic(path: &Path, write: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>) -> io::Result<()> {
    write_atomic_as(path, None, write)
}

/// [`write_atomic`], the new file taking the permissions of `like` and, on Unix, its owner and
/// group (set on the temp file before the rename, so `path` never has other ones). An owner that
/// cannot be kept (changing it needs privileges) is an error and `path` is left as it was.
fn write_atomic_as(
    path: &Path,
    like: Option<&fs::Metadata>,
    write: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>,
) -> io::Result<()> {
    let temp = write_temp(path, like, write)?;
    match fs::rename(&temp, path) {
        Ok(()) => {
            sync_dir(parent_dir(path));
            Ok(())
        }
        Err(e) => {
            let _ = fs::remove_file(&temp);
            Err(e)
        }
    }
}

/// Writes `bytes` to `path` atomically (see [`write_atomic`]).
pub fn write_atomic_bytes(path: &Path, bytes: &[u8]) -> io::Result<()> {
    write_atomic(path, |w| w.write_all(bytes))
}

/// Writes a set of files (`(file name, bytes)`) into the directory `dir` all or nothing: a
/// reader never sees some files of the set new and others old or missing, and a failed write
/// leaves `dir` as it was.
/// - `dir` missing: the files go into a new sibling temp directory `.{dir}.tmp-{pid}-{n}`,
///   which is renamed to `dir` in one step (its parent directories are created).
/// - `dir` existing (other files in it are kept): every file is first written in full to a
///   temp file in `dir` and fsynced; only when all are on disk are they swapped in, each old
///   file moved aside and the new one renamed to its name; if a rename fails, the files
///   swapped so far get their old bytes back and the error names the file.
pub fn write_atomic_set(dir: &Path, files: &[(&str, &[u8])]) -> io::Result<()> {
    if !dir.exists() {
        let parent = parent_dir(dir);
        fs::create_dir_all(parent)?;
        let temp = create_temp_dir(dir)?;
        let result = (|| {
            for (name, bytes) in files {
                let path = temp.join(name);
                let mut f = File::create(&path)?;
                f.write_all(bytes)?;
                f.sync_all()?;
            }
            sync_dir(&temp);
            fs::rename(&temp, dir)
        })();
        return match result {
            Ok(()) => {
                sync_dir(parent);
                Ok(())
            }
            Err(e) => {
                let _ = fs::remove_dir_all(&temp);
                Err(e)
            }
        };
    }
    if let Some((name, _)) = files.iter().find(|(n, _)| dir.join(n).is_dir()) {
        return Err(io::Error::new(io::ErrorKind::IsADirectory, format!("{}: is a directory", dir.join(name).display())));
    }
    let mut staged: Vec<(PathBuf, PathBuf)> = Vec::with_capacity(files.len());
    let remove_staged = |staged: &[(PathBuf, PathBuf)]| {
        for (t, _) in staged {
            let _ = fs::remove_file(t);
        }
    };
    for (name, bytes) in files {
        let target = dir.join(name);
        match write_temp(&target, None, |w| w.write_all(bytes)) {
            Ok(temp) => staged.push((temp, target)),
            Err(e) => {
                remove_staged(&staged);
                return Err(e);
            }
        }
    }
    // Swap in: each old file is moved aside first, so that a failed rename can be undone.
    let mut done: Vec<(PathBuf, Option<PathBuf>)> = Vec::with_capacity(staged.len());
    let mut failure = None;
    for (temp, target) in &staged {
        let aside = if target.exists() {
            match create_temp(target).and_then(|(p, _)| fs::rename(target, &p).map(|()| p)) {
                Ok(p) => Some(p),
                Err(e) => {
                    failure = Some((target.clone(), e));
                    break;
                }
            }
        } else {
            None
        };
        if let Err(e) = fs::rename(temp, target) {
            if let Some(a) = &aside {
                let _ = fs::rename(a, target);
            }
            failure = Some((target.clone(), e));
            break;
        }
        done.push((target.clone(), aside));
    }
    if let Some((target, e)) = failure {
        for (t, aside) in done.iter().rev() {
            match aside {
                Some(a) => {
                    let _ = fs::rename(a, t);
                }
                None => {
                    let _ = fs::remove_file(t);
                }
            }
        }
        remove_staged(&staged);
        return Err(io::Error::new(e.kind(), format!("{}: {e}", target.display())));
    }
    for (_, aside) in &done {
        if let Some(a) = aside {
            let _ = fs::remove_file(a);
        }
    }
    sync_dir(dir);
    Ok(())
}

/// Creates a new empty directory `.{dir}.tmp-{pid}-{n}` beside `dir`.
fn create_temp_dir(dir: &Path) -> io::Result<PathBuf> {
    let name = dir.file_name().ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "the path has no directory name"))?;
    let pid = std::process::id();
    let mut last_err = None;
    for _ in 0..TEMP_ATTEMPTS {
        let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
        let temp = parent_dir(dir).join(format!(".{}.tmp-{pid}-{n}", name.to_string_lossy()));
        match fs::create_dir(&temp) {
            Ok(()) => return Ok(temp),
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => last_err = Some(e),
            Err(e) => return Err(e),
        }
    }
    Err(last_err.unwrap_or_else(|| io::Error::other("cannot create a temporary directory")))
}

/// Writes `bytes` to `path` atomically with the mode and (Unix) owner and group of `like`, the
/// metadata of the file it replaces (see [`write_atomic`]).
pub fn write_atomic_bytes_like(path: &Path, bytes: &[u8], like: &fs::Metadata) -> io::Result<()> {
    write_atomic_as(path, Some(like), |w| w.write_all(bytes))
}

/// Give `file` (at `temp`) the owner and group of `like` where they differ.
#[cfg(unix)]
fn keep_owner(file: &File, temp: &Path, like: &fs::Metadata) -> io::Result<()> {
    use std::os::unix::fs::MetadataExt;
    let now = file.metadata()?;
    if (now.uid(), now.gid()) == (like.uid(), like.gid()) {
        return Ok(());
    }
    std::os::unix::fs::fchown(file, Some(like.uid()), Some(like.gid())).map_err(|e| {
        io::Error::new(
            e.kind(),
            format!(
                "cannot keep the file's owner {}:{} on {} ({e}): expected to run as that owner or with the rights to change owners",
                like.uid(),
                like.gid(),
                temp.display()
            ),
        )
    })
}

#[cfg(not(unix))]
fn keep_owner(_file: &File, _temp: &Path, _like: &fs::Metadata) -> io::Result<()> {
    Ok(())
}

/// Remove the temp files that interrupted writes of `path` left beside it (`.{file}.tmp-{pid}-{n}`
/// of a process that no longer runs: where `/proc` lists the running processes, else temps older
/// than an hour); returns the ones removed. A write of this process is never touched.
pub fn remove_stale_temps(path: &Path) -> Vec<PathBuf> {
    let Some(name) = path.file_name() else { return Vec::new() };
    let prefix = format!(".{}.tmp-", name.to_string_lossy());
    let own = std::process::id();
    let proc_fs = Path::new("/proc/self").exists();
    let Ok(entries) = fs::read_dir(parent_dir(path)) else { return Vec::new() };
    let mut removed = Vec::new();
    for e in entries.flatten() {
        let file_name = e.file_name();
        let Some(rest) = file_name.to_str().and_then(|n| n.strip_prefix(&prefix)) else { continue };
        let Some((pid, n)) = rest.split_once('-') else { continue };
        let (Ok(pid), true) = (pid.parse::<u32>(), !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit())) else { continue };
        if pid == own {
            continue;
        }
        let stale = if proc_fs {
            !Path::new("/proc").join(pid.to_string()).exists()
        } else {
            e.metadata().and_then(|m| m.modified()).is_ok_and(|t| t.elapsed().is_ok_and(|a| a.as_secs() > 3600))
        };
        if stale && e.file_type().is_ok_and(|t| t.is_file()) && fs::remove_file(e.path()).is_ok() {
            removed.push(e.path());
        }
    }
    removed
}

/// Creation (and modification) time written into every workbook's document properties [s since
/// 1970-01-01 UTC]: `SOURCE_DATE_EPOCH` when set (the reproducible-builds convention), else a
/// fixed 2000-01-01T00:00:00Z, so that the same inputs give byte-identical workbooks (the zip
/// entries of rust_xlsxwriter carry a fixed date already).
pub fn workbook_timestamp() -> i64 {
    const FIXED: i64 = 946_684_800;
    std::env::var("SOURCE_DATE_EPOCH").ok().and_then(|s| s.trim().parse::<i64>().ok()).filter(|t| *t >= 0).unwrap_or(FIXED)
}

/// Serializes `workbook` to memory and writes it to `path` atomically. Errors name the path.
pub fn save_workbook_atomic(path: &Path, workbook: &mut Workbook) -> Result<(), OutputError> {
    let created = ExcelDateTime::from_timestamp(workbook_timestamp()).map_err(|e| OutputError::xlsx(path, e))?;
    workbook.set_properties(&DocProperties::new().set_creation_datetime(&created));
    // The fastest deflate level: the default (6) spent as long compressing a 100k-row sheet as
    // writing it, for a file about a tenth smaller. Still byte-deterministic.
    workbook.set_zip_compression_level(1);
    let bytes = workbook.save_to_buffer().map_err(|e| OutputError::xlsx(path, e))?;
    write_atomic_bytes(path, &bytes).map_err(|e| OutputError::io(path, e))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
pub(crate) mod tests {
    use super::*;

    /// A fresh, empty directory under the system temp dir.
    pub(crate) fn test_dir(tag: &str) -> PathBuf {
        let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("robomach-atomic-{tag}-{}-{n}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn entries(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> =
            fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    }

    #[test]
    fn a_set_of_files_is_written_all_or_nothing() {
        let dir = test_dir("set");
        // A missing directory: created with every file in one rename, nothing else left.
        let out = dir.join("pages");
        write_atomic_set(&out, &[("A.src", b"new a"), ("A.dat", b"new dat")]).unwrap();
        assert_eq!(entries(&out), ["A.dat", "A.src"]);
        assert_eq!(fs::read(out.join("A.src")).unwrap(), b"new a");
        assert_eq!(entries(&dir), ["pages"]);
        // A missing directory and a file that cannot be written: no directory, no temp.
        let bad = dir.join("bad");
        assert!(write_atomic_set(&bad, &[("ok.txt", b"x"), ("no/such/folder.txt", b"y")]).is_err());
        assert!(!bad.exists());
        assert_eq!(entries(&dir), ["pages"]);
        // An existing directory where the second file cannot be written (a non-empty folder
        // holds its name): the first keeps its old bytes, no temp file is left, other files stay.
        fs::write(out.join("keep.txt"), b"mine").unwrap();
        fs::create_dir_all(out.join("A.dat").with_extension("blocked").join("x")).unwrap();
        let r = write_atomic_set(&out, &[("A.src", b"newer a"), ("A.blocked", b"z")]);
        assert!(r.is_err());
        assert_eq!(fs::read(out.join("A.src")).unwrap(), b"new a", "nothing of the set is replaced");
        assert_eq!(entries(&out), ["A.blocked", "A.dat", "A.src", "keep.txt"]);
        // and a good set replaces the old files, keeping the others
        write_atomic_set(&out, &[("A.src", b"newest a"), ("A.dat", b"newest dat")]).unwrap();
        assert_eq!(fs::read(out.join("A.dat")).unwrap(), b"newest dat");
        assert_eq!(fs::read(out.join("keep.txt")).unwrap(), b"mine");
        assert_eq!(entries(&out), ["A.blocked", "A.dat", "A.src", "keep.txt"]);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn atomic_write_content_lands() {
        let dir = test_dir("lands");
        let path = dir.join("out.txt");
        write_atomic(&path, |w| w.write_all(b"first")).unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"first");
        write_atomic_bytes(&path, b"second, longer").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"second, longer");
        assert_eq!(entries(&dir), vec!["out.txt".to_string()]);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn atomic_write_error_leaves_target_and_no_temp() {
        let dir = test_dir("error");
        let path = dir.join("out.txt");
        fs::write(&path, b"old content").unwrap();
        let err = write_atomic(&path, |w| {
            w.write_all(b"partial new content")?;
            Err(io::Error::other("boom"))
        })
        .unwrap_err();
        assert_eq!(err.to_string(), "boom");
        assert_eq!(fs::read(&path).unwrap(), b"old content");
        assert_eq!(entries(&dir), vec!["out.txt".to_string()]);

        // Also when the target did not exist: nothing is created.
        let fresh = dir.join("fresh.txt");
        assert!(write_atomic(&fresh, |_| Err(io::Error::other("boom"))).is_err());
        assert!(!fresh.exists());
        assert_eq!(entries(&dir), vec!["out.txt".to_string()]);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn atomic_write_rename_failure_removes_temp() {
        // The target is a non-empty directory: the rename fails, the temp must go away.
        let dir = test_dir("rename");
        let target = dir.join("taken");
        fs::create_dir_all(target.join("inside")).unwrap();
        assert!(write_atomic_bytes(&target, b"x").is_err());
        assert_eq!(entries(&dir), vec!["taken".to_string()]);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn atomic_write_missing_directory_is_an_error() {
        let dir = test_dir("missing");
        let path = dir.join("no/such/dir/out.txt");
        assert!(write_atomic_bytes(&path, b"x").is_err());
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn atomic_workbook_save_and_error_display() {
        let dir = test_dir("xlsx");
        let path = dir.join("book.xlsx");
        let mut wb = Workbook::new();
        wb.add_worksheet().write_string(0, 0, "hello").unwrap();
        save_workbook_atomic(&path, &mut wb).unwrap();
        let bytes = fs::read(&path).unwrap();
        assert_eq!(&bytes[..2], b"PK");

        let bad = dir.join("no/such/book.xlsx");
        let err = save_workbook_atomic(&bad, &mut wb).unwrap_err();
        let msg = err.to_string();
        assert!(msg.starts_with("cannot write "), "{msg}");
        assert!(msg.contains("book.xlsx"), "{msg}");
        fs::remove_dir_all(&dir).unwrap();
    }
}
