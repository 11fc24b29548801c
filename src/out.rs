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

/// Writes `bytes` to `path` through a temporary file in the same directory
/// and a rename, so that a failed run never leaves a truncated file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), Failure> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let res = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    res.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Failure::Input(format!(
            "error: cannot write `{}`: {e}\n  = help: check that the directory exists and is writable",
            path.display()
        ))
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
