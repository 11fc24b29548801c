//! Errors with exit codes, and output files that never destroy what is not
//! ours.
//!
//! An [`Output`] is opened *before* any work (so a bad path fails in
//! milliseconds, not after the run), written as results are produced, and
//! committed by [`Output::finish`]:
//!
//! - `-`, `/dev/stdout`, `/dev/stderr`, `/dev/fd/N` and `/proc/self/fd/N`
//!   are written to the already open descriptor, in place, never by rename
//!   (`-o /dev/stdout >> run.log` appends to run.log).
//! - An existing device, FIFO or terminal is opened and written in place.
//! - Anything else is written to a fresh temporary file in the target's
//!   directory (`tempfile::NamedTempFile`: `O_EXCL`, random name, so a
//!   planted symlink cannot redirect it) and renamed over the target at the
//!   end. A symbolic link chain is followed to its last link, so the links
//!   survive (a dangling chain creates the file the last link names, it never
//!   turns a middle link into a regular file). The target's permission bits
//!   are kept; a new file gets `0666 & !umask` like any other tool's.
//! - An output that is one of the inputs (same device and inode) is refused.
//! - The temporary file is removed when the run fails, and by the signal
//!   handler on SIGINT/SIGTERM.

use std::fs::{File, Permissions};
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

/// A failed command. Exit codes (docs/commands.md): 1 usage, 2 input
/// error, 3 did not converge, 4 diverged (results so far written), 130
/// interrupted (results so far written).
#[derive(Debug)]
pub enum Failure {
    Usage(String),
    Input(String),
    NoConvergence(String),
    Diverged(String),
    Interrupted(String),
}

impl Failure {
    pub fn code(&self) -> u8 {
        match self {
            Failure::Usage(_) => 1,
            Failure::Input(_) => 2,
            Failure::NoConvergence(_) => 3,
            Failure::Diverged(_) => 4,
            Failure::Interrupted(_) => 130,
        }
    }
    pub fn message(&self) -> &str {
        match self {
            Failure::Usage(m)
            | Failure::Input(m)
            | Failure::NoConvergence(m)
            | Failure::Diverged(m)
            | Failure::Interrupted(m) => m,
        }
    }
}

pub type CmdResult = Result<(), Failure>;

/// The version of the JSON output schema (docs/output.md). Bumped when a
/// field is removed or changes meaning; new fields do not bump it.
pub const SCHEMA_VERSION: u32 = 1;

// ---------------------------------------------------------------------------
// Signals.

/// Set by the SIGINT/SIGTERM handler while a long run is polling for it.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);
/// True while a loop checks [`interrupted`] at its output samples; outside
/// such loops the handler removes the temporary files and exits at once.
static POLLING: AtomicBool = AtomicBool::new(false);
/// Temporary files to remove if the process is stopped by a signal.
static TEMPS: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Installs the SIGINT/SIGTERM handler (once, at start-up).
pub fn install_signal_handler() {
    let _ = ctrlc::set_handler(|| {
        if POLLING.load(Ordering::SeqCst) && !INTERRUPTED.swap(true, Ordering::SeqCst) {
            // The running loop stops at its next output sample and writes
            // what it has, marked partial; a second signal exits at once.
            return;
        }
        remove_temps();
        eprintln!("\ninterrupted");
        std::process::exit(130);
    });
}

fn remove_temps() {
    if let Ok(t) = TEMPS.lock() {
        for p in t.iter() {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// Whether SIGINT/SIGTERM arrived since [`Polling::start`].
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

/// While alive, a signal only sets [`interrupted`] (the loop's own output
/// samples check it); dropped, signals exit at once again.
pub struct Polling;

impl Polling {
    pub fn start() -> Polling {
        POLLING.store(true, Ordering::SeqCst);
        Polling
    }
}

impl Drop for Polling {
    fn drop(&mut self) {
        POLLING.store(false, Ordering::SeqCst);
    }
}

// ---------------------------------------------------------------------------
// Paths.

fn write_error(path: &Path, e: &io::Error) -> Failure {
    Failure::Input(format!(
        "error: cannot write `{}`: {e}\n  = help: check that the directory exists and is writable\n",
        path.display()
    ))
}

/// A descriptor named by the path itself: `-`, `/dev/stdout`, `/dev/fd/N`…
fn fd_of(p: &Path) -> Option<i32> {
    let s = p.to_str()?;
    match s {
        "-" | "/dev/stdout" => Some(1),
        "/dev/stderr" => Some(2),
        _ => s
            .strip_prefix("/dev/fd/")
            .or_else(|| s.strip_prefix("/proc/self/fd/"))
            .and_then(|n| n.parse().ok()),
    }
}

/// Where a path leads.
#[derive(Debug, Clone, PartialEq)]
enum Resolved {
    /// An open descriptor of ours.
    Fd(i32),
    /// A path that exists and is not a regular file (device, FIFO).
    Special(PathBuf),
    /// A regular file, existing or to be created, after every symlink.
    File(PathBuf),
}

/// Follows a symlink chain one link at a time (at most 40, as the kernel).
fn resolve(path: &Path) -> io::Result<Resolved> {
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        if let Some(fd) = fd_of(&p) {
            return Ok(Resolved::Fd(fd));
        }
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let l = std::fs::read_link(&p)?;
                p = if l.is_absolute() {
                    l
                } else {
                    p.parent().unwrap_or(Path::new("")).join(l)
                };
            }
            Ok(m) if m.is_dir() => {
                return Err(io::Error::new(
                    io::ErrorKind::IsADirectory,
                    "it is a directory",
                ))
            }
            Ok(m) if !m.is_file() => return Ok(Resolved::Special(p)),
            _ => return Ok(Resolved::File(p)),
        }
    }
    Err(io::Error::other("too many levels of symbolic links"))
}

/// (device, inode) of an existing file, following symlinks.
fn identity(p: &Path) -> Option<(u64, u64)> {
    std::fs::metadata(p).ok().map(|m| (m.dev(), m.ino()))
}

/// A comparable key for "the same output": the inode when the file exists,
/// else the canonical directory plus the name.
fn key(r: &Resolved) -> Option<(u64, u64, PathBuf)> {
    match r {
        Resolved::Fd(fd) => Some((u64::MAX, *fd as u64, PathBuf::new())),
        Resolved::Special(p) | Resolved::File(p) => {
            if let Some((d, i)) = identity(p) {
                return Some((d, i, PathBuf::new()));
            }
            let dir = p.parent().filter(|d| !d.as_os_str().is_empty());
            let dir = std::fs::canonicalize(dir.unwrap_or(Path::new("."))).ok()?;
            Some((0, 0, dir.join(p.file_name()?)))
        }
    }
}

/// Refuses two outputs that name one file (`--model-file x -o x`).
/// `outs` are (option, path) pairs; `None` paths are skipped.
pub fn check_distinct(outs: &[(&str, Option<&Path>)]) -> Result<(), Failure> {
    let mut seen: Vec<(&str, &Path, (u64, u64, PathBuf))> = Vec::new();
    for (opt, p) in outs {
        let Some(p) = p else { continue };
        let Some(k) = resolve(p).ok().as_ref().and_then(key) else {
            continue;
        };
        if let Some((o2, p2, _)) = seen.iter().find(|s| s.2 == k) {
            return Err(Failure::Usage(format!(
                "error: {opt} `{}` and {o2} `{}` are the same file; one would overwrite the other\n  = help: give each output its own file\n",
                p.display(),
                p2.display()
            )));
        }
        seen.push((opt, p, k));
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// Output.

/// Standard output that shrugs off a closed pipe (`| head` is not an error
/// of ours): the rest of the output is discarded.
struct Stdout {
    closed: bool,
}

impl Write for Stdout {
    fn write(&mut self, b: &[u8]) -> io::Result<usize> {
        if !self.closed && io::stdout().lock().write_all(b).is_err() {
            self.closed = true;
        }
        Ok(b.len())
    }
    fn flush(&mut self) -> io::Result<()> {
        if !self.closed && io::stdout().lock().flush().is_err() {
            self.closed = true;
        }
        Ok(())
    }
}

enum Kind {
    Stdout(BufWriter<Stdout>),
    InPlace(BufWriter<File>),
    Temp {
        w: BufWriter<tempfile::NamedTempFile>,
        target: PathBuf,
        perms: Option<Permissions>,
    },
}

/// An output opened before the run; see the module docs.
pub struct Output {
    kind: Kind,
    path: PathBuf,
}

impl Output {
    /// Opens `path` (standard output for `None` or `-`), refusing one that
    /// is one of `inputs`.
    pub fn open(path: Option<&Path>, inputs: &[&Path]) -> Result<Output, Failure> {
        let path = path.unwrap_or(Path::new("-"));
        let fail = |e: io::Error| write_error(path, &e);
        let r = resolve(path).map_err(|e| {
            if e.kind() == io::ErrorKind::IsADirectory {
                Failure::Input(format!(
                    "error: cannot write `{}`: it is a directory\n  = help: give a file name\n",
                    path.display()
                ))
            } else {
                fail(e)
            }
        })?;
        if let Resolved::File(p) | Resolved::Special(p) = &r {
            if let Some(id) = identity(p) {
                if let Some(i) = inputs.iter().find(|i| identity(i) == Some(id)) {
                    return Err(Failure::Usage(format!(
                        "error: the output `{}` is the input `{}`; writing it would destroy the input\n  = help: give another output file\n",
                        path.display(),
                        i.display()
                    )));
                }
            }
        }
        let kind = match r {
            Resolved::Fd(1) => {
                Kind::Stdout(BufWriter::with_capacity(1 << 16, Stdout { closed: false }))
            }
            Resolved::Fd(fd) => {
                // SAFETY: borrow_raw only wraps the number; try_clone_to_owned
                // dup()s it and fails with EBADF if it is not open.
                let owned = unsafe { std::os::fd::BorrowedFd::borrow_raw(fd) }
                    .try_clone_to_owned()
                    .map_err(fail)?;
                Kind::InPlace(BufWriter::with_capacity(1 << 16, File::from(owned)))
            }
            Resolved::Special(p) => {
                let f = std::fs::OpenOptions::new()
                    .write(true)
                    .open(&p)
                    .map_err(fail)?;
                Kind::InPlace(BufWriter::with_capacity(1 << 16, f))
            }
            Resolved::File(target) => {
                let dir = target
                    .parent()
                    .filter(|p| !p.as_os_str().is_empty())
                    .unwrap_or(Path::new("."));
                if !dir.is_dir() {
                    return Err(Failure::Input(format!(
                        "error: cannot write `{}`: the directory `{}` does not exist\n  = help: create it first, or write elsewhere\n",
                        path.display(),
                        dir.display()
                    )));
                }
                let perms = std::fs::metadata(&target).ok().map(|m| m.permissions());
                let name = target
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_else(|| "out".into());
                let tmp = tempfile::Builder::new()
                    .prefix(&format!(".{name}."))
                    .suffix(".tmp")
                    .permissions(Permissions::from_mode(0o666))
                    .tempfile_in(dir)
                    .map_err(fail)?;
                if let Ok(mut t) = TEMPS.lock() {
                    t.push(tmp.path().to_path_buf());
                }
                Kind::Temp {
                    w: BufWriter::with_capacity(1 << 20, tmp),
                    target,
                    perms,
                }
            }
        };
        Ok(Output {
            kind,
            path: path.to_path_buf(),
        })
    }

    /// Whether [`Output::patch`] can rewrite earlier bytes.
    pub fn can_seek(&self) -> bool {
        matches!(self.kind, Kind::Temp { .. })
    }

    /// The path as given.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The writer.
    pub fn w(&mut self) -> &mut dyn Write {
        match &mut self.kind {
            Kind::Stdout(w) => w,
            Kind::InPlace(w) => w,
            Kind::Temp { w, .. } => w,
        }
    }

    /// Overwrites bytes at `offset` from the start and returns to the end;
    /// `Ok(false)` when the output cannot seek (standard output, a pipe).
    pub fn patch(&mut self, offset: u64, bytes: &[u8]) -> io::Result<bool> {
        let Kind::Temp { w, .. } = &mut self.kind else {
            return Ok(false);
        };
        w.flush()?;
        let f = w.get_mut().as_file_mut();
        let end = f.stream_position()?;
        f.seek(SeekFrom::Start(offset))?;
        f.write_all(bytes)?;
        f.seek(SeekFrom::Start(end))?;
        Ok(true)
    }

    /// Maps a write error to a failure naming the file.
    pub fn err(&self, e: io::Error) -> Failure {
        write_error(&self.path, &e)
    }

    /// Flushes and commits (renames a temporary file over its target).
    pub fn finish(self) -> Result<(), Failure> {
        let path = self.path;
        let fail = |e: io::Error| write_error(&path, &e);
        match self.kind {
            Kind::Stdout(mut w) => w.flush().map_err(fail),
            Kind::InPlace(mut w) => w.flush().map_err(fail),
            Kind::Temp { w, target, perms } => {
                let tmp = w.into_inner().map_err(|e| fail(e.into_error()))?;
                let tpath = tmp.path().to_path_buf();
                let res = (|| {
                    tmp.as_file().sync_all()?;
                    if let Some(p) = perms {
                        tmp.as_file().set_permissions(p)?;
                    }
                    tmp.persist(&target).map_err(|e| e.error)?;
                    Ok(())
                })();
                if let Ok(mut t) = TEMPS.lock() {
                    t.retain(|p| *p != tpath);
                }
                res.map_err(fail)
            }
        }
    }
}

/// Writes `bytes` to `path` atomically (see [`Output`]).
#[allow(dead_code)] // the one-shot form for commands that write a whole file at once
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), Failure> {
    let mut o = Output::open(Some(path), &[])?;
    o.w().write_all(bytes).map_err(|e| write_error(path, &e))?;
    o.finish()
}

/// Streams an output file through `f` (see [`Output`]).
pub fn write_with(
    path: &Path,
    f: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), Failure> {
    let mut o = Output::open(Some(path), &[])?;
    f(o.w()).map_err(|e| write_error(path, &e))?;
    o.finish()
}

/// Writes to a file atomically, or to stdout when `path` is `None` or `-`.
pub fn emit(path: Option<&Path>, bytes: &[u8]) -> Result<(), Failure> {
    let mut o = Output::open(path, &[])?;
    let p = o.path().to_path_buf();
    o.w().write_all(bytes).map_err(|e| write_error(&p, &e))?;
    o.finish()
}

/// The input files of a loaded netlist (the netlist and its includes).
pub fn inputs(parsed: &sncircuit_netlist::Parsed) -> Vec<PathBuf> {
    parsed
        .sources
        .files()
        .filter_map(|(_, f)| f.path.clone())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fd_paths_are_descriptors() {
        assert_eq!(fd_of(Path::new("-")), Some(1));
        assert_eq!(fd_of(Path::new("/dev/stdout")), Some(1));
        assert_eq!(fd_of(Path::new("/dev/fd/7")), Some(7));
        assert_eq!(fd_of(Path::new("/proc/self/fd/3")), Some(3));
        assert_eq!(fd_of(Path::new("out.csv")), None);
    }

    #[test]
    fn dangling_chain_resolves_to_last_link_target() {
        let d = tempfile::tempdir().unwrap();
        let a = d.path().join("a");
        let b = d.path().join("b");
        std::os::unix::fs::symlink("b", &a).unwrap();
        std::os::unix::fs::symlink("c", &b).unwrap();
        assert_eq!(resolve(&a).unwrap(), Resolved::File(d.path().join("c")));
        write_atomic(&a, b"x").unwrap();
        assert!(std::fs::symlink_metadata(&b)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(std::fs::read(d.path().join("c")).unwrap(), b"x");
    }

    /// The old temporary name `.NAME.PID.tmp` was opened following
    /// symlinks: a link planted there redirected the write to its target.
    #[test]
    fn planted_link_at_the_old_temporary_name() {
        let d = tempfile::tempdir().unwrap();
        let victim = d.path().join("victim");
        std::fs::write(&victim, "precious").unwrap();
        let planted = d.path().join(format!(".x.csv.{}.tmp", std::process::id()));
        std::os::unix::fs::symlink(&victim, &planted).unwrap();
        let a = Output::open(Some(&d.path().join("x.csv")), &[]).unwrap();
        let b = Output::open(Some(&d.path().join("x.csv")), &[]).unwrap();
        let (Kind::Temp { w: wa, .. }, Kind::Temp { w: wb, .. }) = (&a.kind, &b.kind) else {
            panic!("a regular file goes through a temporary file");
        };
        assert_ne!(
            wa.get_ref().path(),
            wb.get_ref().path(),
            "names must be random"
        );
        assert_ne!(wa.get_ref().path(), planted);
        drop(b);
        let mut a = a;
        a.w().write_all(b"new").unwrap();
        a.finish().unwrap();
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
        assert_eq!(
            std::fs::read_to_string(d.path().join("x.csv")).unwrap(),
            "new"
        );
        assert!(std::fs::symlink_metadata(&planted)
            .unwrap()
            .file_type()
            .is_symlink());
    }

    #[test]
    fn failed_output_leaves_no_temp() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("x.csv");
        {
            let mut o = Output::open(Some(&p), &[]).unwrap();
            o.w().write_all(b"partial").unwrap();
            // dropped without finish: a failed run
        }
        assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 0);
    }
}
