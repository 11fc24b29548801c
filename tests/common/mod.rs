//! Helpers shared by the end-to-end tests of the `sncircuit` binary.
//!
//! Every run sets `NO_COLOR=1` (diagnostics are compared as plain text) and
//! `COLUMNS=1000` (clap does not wrap help text, so each example of an
//! `Example:` section stays on one line).

#![allow(dead_code)]

#[path = "../../crates/solve/tests/common/oracle.rs"]
pub mod oracle;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// Whether `ngspice` runs: the tests that cross-check against it skip,
/// with a message, when it does not (users may not have it; `.ci/run`
/// installs it).
pub fn ngspice_available() -> bool {
    Command::new("ngspice")
        .arg("--version")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// The binary under test.
pub const BIN: &str = env!("CARGO_BIN_EXE_sncircuit");

/// The root of the workspace (the package that owns these tests).
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A bundled paper netlist, `netlists/paper/NAME`.
pub fn paper(name: &str) -> PathBuf {
    repo().join("netlists").join("paper").join(name)
}

/// A test fixture, `tests/fixtures/NAME`.
pub fn fixture(name: &str) -> PathBuf {
    repo().join("tests").join("fixtures").join(name)
}

/// The bundled paper netlists (every `netlists/paper/*.cir`), sorted.
pub fn paper_netlists() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(repo().join("netlists").join("paper"))
        .expect("netlists/paper exists")
        .map(|e| e.expect("readable directory entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "cir"))
        .collect();
    v.sort();
    assert!(
        v.len() >= 4,
        "expected the four bundled paper netlists, found {v:?}"
    );
    v
}

/// A finished run of the binary.
#[derive(Debug)]
pub struct Run {
    pub args: Vec<String>,
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

impl Run {
    /// Asserts the exit code, printing the whole run otherwise.
    #[track_caller]
    pub fn code(&self, expected: i32) -> &Self {
        assert_eq!(
            self.code, expected,
            "`sncircuit {}` exited with {} (expected {expected})\n--- stdout ---\n{}\n--- stderr ---\n{}",
            self.args.join(" "),
            self.code,
            self.stdout,
            self.stderr
        );
        self
    }

    /// Asserts exit code 0.
    #[track_caller]
    pub fn ok(&self) -> &Self {
        self.code(0)
    }

    /// Asserts that stderr contains `needle`.
    #[track_caller]
    pub fn stderr_has(&self, needle: &str) -> &Self {
        assert!(
            self.stderr.contains(needle),
            "stderr of `sncircuit {}` lacks {needle:?}:\n{}",
            self.args.join(" "),
            self.stderr
        );
        self
    }

    /// Parses stdout as JSON.
    #[track_caller]
    pub fn json(&self) -> serde_json::Value {
        serde_json::from_str(&self.stdout).unwrap_or_else(|e| {
            panic!(
                "stdout of `sncircuit {}` is not JSON ({e}):\n{}",
                self.args.join(" "),
                self.stdout
            )
        })
    }
}

/// A command for the binary with a stable environment, run in `dir`.
pub fn command_in(dir: &Path, args: &[&str]) -> Command {
    let mut c = Command::new(BIN);
    c.args(args)
        .current_dir(dir)
        .env("NO_COLOR", "1")
        .env("COLUMNS", "1000")
        .stdin(Stdio::null());
    c
}

/// Runs the binary with `args` in directory `dir`.
pub fn run_in(dir: &Path, args: &[&str]) -> Run {
    let out = command_in(dir, args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {BIN}: {e}"));
    Run {
        args: args.iter().map(|s| s.to_string()).collect(),
        // A signal (no code) is reported as -1, which no assertion expects.
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// Runs the binary with `args` in the repository root (so that the paths of
/// the help examples, `netlists/paper/...`, resolve).
pub fn run(args: &[&str]) -> Run {
    run_in(&repo(), args)
}

/// A path as a `&str` argument.
pub fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// A CSV file of numbers as written by `sncircuit` (no quoting; `#`
/// comment lines, the partial-result marker, are skipped).
#[derive(Debug, Clone)]
pub struct Csv {
    pub header: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl Csv {
    #[track_caller]
    pub fn parse(text: &str) -> Csv {
        let mut lines = text.lines();
        let header: Vec<String> = lines
            .next()
            .unwrap_or_else(|| panic!("empty CSV"))
            .split(',')
            .map(str::to_string)
            .collect();
        // A run that stopped early ends with `# partial: …` (docs/output.md).
        let rows: Vec<Vec<f64>> = lines
            .filter(|l| !l.starts_with('#'))
            .enumerate()
            .map(|(k, l)| {
                let row: Vec<f64> = l
                    .split(',')
                    .map(|x| {
                        x.parse::<f64>().unwrap_or_else(|e| {
                            panic!("CSV row {} field {x:?} is not a number: {e}", k + 2)
                        })
                    })
                    .collect();
                assert_eq!(
                    row.len(),
                    header.len(),
                    "CSV row {} has {} fields, the header {}",
                    k + 2,
                    row.len(),
                    header.len()
                );
                row
            })
            .collect();
        Csv { header, rows }
    }

    #[track_caller]
    pub fn read(path: &Path) -> Csv {
        let text = std::fs::read_to_string(path)
            .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
        Csv::parse(&text)
    }

    /// The index of column `name`.
    #[track_caller]
    pub fn col(&self, name: &str) -> usize {
        self.header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name:?} in {:?}", self.header))
    }

    /// Column `name` as a vector.
    #[track_caller]
    pub fn column(&self, name: &str) -> Vec<f64> {
        let k = self.col(name);
        self.rows.iter().map(|r| r[k]).collect()
    }
}

/// Names of the files in `dir` that look like leftover temporary files of
/// an atomic write (`.NAME.PID.tmp`) or any other `*.tmp`.
pub fn temp_files(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .expect("readable directory")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect()
}

/// Waits, up to `limit`, until a temporary output file (`*.tmp`) in `dir`
/// holds more than `bytes` (rows are streaming to disk); returns whether it
/// did.
pub fn wait_for_temp_growth(dir: &Path, bytes: u64, limit: std::time::Duration) -> bool {
    let start = std::time::Instant::now();
    loop {
        let big = std::fs::read_dir(dir)
            .expect("readable directory")
            .any(|e| {
                let e = e.expect("entry");
                e.file_name().to_string_lossy().ends_with(".tmp")
                    && e.metadata().is_ok_and(|m| m.len() > bytes)
            });
        if big || start.elapsed() > limit {
            return big;
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
}

/// Sends the signal `sig` ("INT", "TERM") to process `pid` with kill(1).
pub fn send_signal(pid: u32, sig: &str) {
    let st = Command::new("kill")
        .args([&format!("-{sig}"), &pid.to_string()])
        .status()
        .expect("kill runs");
    assert!(st.success(), "kill -{sig} {pid} failed");
}

/// All file names in `dir`, sorted.
pub fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .expect("readable directory")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Relative difference, with `floor` as the smallest scale.
pub fn rel(a: f64, b: f64, floor: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(floor)
}
