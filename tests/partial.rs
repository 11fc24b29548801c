//! Issue 13, what was missing: the operating point's progress line (never
//! in a pipe), the JSON document of a run that fails (`partial` and
//! `error`, for `tran`, `dc sweep`, `dc NETLIST` and `op`), and `--plot`
//! and `--json` on `dc NETLIST`.

mod common;

use common::*;

/// The progress line of a long `op` goes to a terminal only: with stderr a
/// pipe (as here), and the display's delay set to zero so that it would
/// draw at the first iteration, stderr carries no progress text or
/// terminal control sequence, and stdout the same operating point as with
/// `--quiet`. (indicatif also refuses to draw to a non-terminal; the
/// test holds either way, it checks what the user sees.)
#[test]
fn op_progress_is_not_printed_to_a_pipe() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    run_in(
        d,
        &[
            "gen",
            "random",
            "--nodes",
            "3000",
            "--avg-degree",
            "3",
            "--seed",
            "1",
            "--sources",
            "2",
            "-o",
            "big.cir",
        ],
    )
    .ok();
    let out = command_in(d, &["op", "big.cir"])
        .env("SNCIRCUIT_PROGRESS_DELAY_MS", "0")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    let err = String::from_utf8_lossy(&out.stderr);
    for needle in ["\u{1b}[", "iteration", "newton", "\r"] {
        assert!(!err.contains(needle), "stderr has {needle:?}: {err}");
    }
    let quiet = run_in(d, &["--quiet", "op", "big.cir"]);
    quiet.ok();
    assert_eq!(String::from_utf8_lossy(&out.stdout), quiet.stdout);
}
