//! Errors with exit codes, and atomic output files.

use std::io::Write;
use std::path::{Path, PathBuf};

/// A failed command. Exit codes (docs/commands.md): 1 usage, 2 input
/// error, 3 did not converge, 4 diverged (results so far written).
#[derive(Debug)]
pub enum Failure {
    Usage(String),
    Input(String),
    NoConvergence(String),
    Diverged(String),
}

impl Failure {
    pub fn code(&self) -> u8 {
        match self {
            Failure::Usage(_) => 1,
            Failure::Input(_) => 2,
            Failure::NoConvergence(_) => 3,
            Failure::Diverged(_) => 4,
        }
    }
    pub fn message(&self) -> &str {
        match self {
            Failure::Usage(m)
            | Failure::Input(m)
            | Failure::NoConvergence(m)
            | Failure::Diverged(m) => m,
        }
    }
}

pub type CmdResult = Result<(), Failure>;

/// Writes `bytes` to `path`; see [`write_with`].
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), Failure> {
    write_with(path, |w| w.write_all(bytes))
}

/// Writes an output file without ever leaving a half-written one: a regular
/// file (or a new path) is written to a temporary file in the same directory
/// and renamed into place at the end; a symbolic link is followed, so the link
/// survives and its target is replaced. Anything else that already exists — a
/// device such as `/dev/null`, a FIFO, a terminal — is written in place:
/// renaming over it would replace the device node with a regular file (as
/// root, that breaks `/dev/null` for every other program on the machine).
pub fn write_with(
    path: &Path,
    f: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), Failure> {
    let fail = |e: std::io::Error| {
        Failure::Input(format!(
            "error: cannot write `{}`: {e}\n  = help: check that the directory exists and is writable",
            path.display()
        ))
    };
    // Follow symlinks; a path that does not exist yet is written as given.
    let (target, special) = match std::fs::metadata(path) {
        Ok(m) if !m.is_file() && !m.is_dir() => (path.to_path_buf(), true),
        Ok(m) if m.is_file() => (std::fs::canonicalize(path).map_err(fail)?, false),
        Ok(_) => {
            return Err(Failure::Input(format!(
                "error: cannot write `{}`: it is a directory\n  = help: give a file name",
                path.display()
            )))
        }
        // A dangling symlink: create its target, keep the link.
        Err(_) => match std::fs::read_link(path) {
            Ok(link) => (path.parent().unwrap_or(Path::new(".")).join(link), false),
            Err(_) => (path.to_path_buf(), false),
        },
    };
    if special {
        let file = std::fs::OpenOptions::new()
            .write(true)
            .open(&target)
            .map_err(fail)?;
        let mut w = std::io::BufWriter::with_capacity(1 << 20, file);
        return f(&mut w).and_then(|_| w.flush()).map_err(fail);
    }
    let dir = target
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."));
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let res = (|| -> std::io::Result<()> {
        let file = std::fs::File::create(&tmp)?;
        let mut w = std::io::BufWriter::with_capacity(1 << 20, file);
        f(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        std::fs::rename(&tmp, &target)
    })();
    res.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        fail(e)
    })
}

/// Writes to a file atomically, or to stdout when `path` is `None` or `-`.
pub fn emit(path: Option<&Path>, bytes: &[u8]) -> Result<(), Failure> {
    match path {
        Some(p) if p.as_os_str() != "-" => write_atomic(p, bytes),
        _ => {
            let mut so = std::io::stdout().lock();
            // A closed pipe (e.g. `| head`) is not an error of ours.
            let _ = so.write_all(bytes);
            let _ = so.flush();
            Ok(())
        }
    }
}
