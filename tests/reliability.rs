//! Regression tests for issue 15 (reliability): inputs that used to panic,
//! hang or exhaust memory now end quickly with a documented exit code and a
//! short message. Every run has a time limit and is killed when it expires
//! (the old behaviour of each case is given in its comment).
//!
//! Exit codes (README): 0 ok, 1 usage, 2 input error, 3 did not converge,
//! 4 diverged.

mod common;

use common::*;
use std::io::Read;
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

/// A finished (or killed) run.
struct Timed {
    args: String,
    /// None when killed at the time limit or ended by a signal.
    code: Option<i32>,
    timed_out: bool,
    secs: f64,
    stdout_len: usize,
    stderr: String,
}

/// Runs the binary in `dir`, killing it after `limit`. stdout is counted,
/// not kept; stderr is kept (up to 1 MB).
fn timed(dir: &Path, args: &[&str], limit: Duration) -> Timed {
    let mut child = command_in(dir, args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot run {BIN}: {e}"));
    let mut so = child.stdout.take().unwrap();
    let mut se = child.stderr.take().unwrap();
    let t_out = std::thread::spawn(move || {
        let mut buf = [0u8; 1 << 16];
        let mut n = 0usize;
        while let Ok(k) = so.read(&mut buf) {
            if k == 0 {
                break;
            }
            n += k;
        }
        n
    });
    let t_err = std::thread::spawn(move || {
        let mut keep = Vec::new();
        let mut buf = [0u8; 1 << 16];
        while let Ok(k) = se.read(&mut buf) {
            if k == 0 {
                break;
            }
            if keep.len() < 1 << 20 {
                keep.extend_from_slice(&buf[..k]);
            }
        }
        keep
    });
    let start = Instant::now();
    let (status, timed_out) = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break (Some(s), false);
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            break (None, true);
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let secs = start.elapsed().as_secs_f64();
    Timed {
        args: args.join(" "),
        code: status.and_then(|s| s.code()),
        timed_out,
        secs,
        stdout_len: t_out.join().unwrap(),
        stderr: String::from_utf8_lossy(&t_err.join().unwrap()).into_owned(),
    }
}

impl Timed {
    #[track_caller]
    fn code(&self, want: i32) -> &Self {
        assert!(
            !self.timed_out,
            "`sncircuit {}` was killed after {:.1} s (hang)\n{}",
            self.args, self.secs, self.stderr
        );
        assert_eq!(
            self.code,
            Some(want),
            "`sncircuit {}` exited with {:?} (expected {want})\n{}",
            self.args,
            self.code,
            self.stderr
        );
        assert!(
            !self.stderr.contains("panicked"),
            "`sncircuit {}` panicked:\n{}",
            self.args,
            self.stderr
        );
        self
    }

    #[track_caller]
    fn stderr_has(&self, needle: &str) -> &Self {
        assert!(
            self.stderr.contains(needle),
            "stderr of `sncircuit {}` lacks {needle:?}:\n{}",
            self.args,
            self.stderr
        );
        self
    }

    /// No run of 25 or more digits: numbers are printed in short form.
    #[track_caller]
    fn short_numbers(&self) -> &Self {
        let mut run = 0usize;
        for c in self.stderr.chars() {
            run = if c.is_ascii_digit() { run + 1 } else { 0 };
            assert!(run < 25, "a {run}-digit number in:\n{}", self.stderr);
        }
        self
    }
}

const SHORT: Duration = Duration::from_secs(30);

// ---------------------------------------------------------------------------
// Panics

/// `dc sweep --step` with a step so small that `span/h` overflows usize (or
/// is infinite) wrapped in `as usize` and indexed out of bounds (exit 101,
/// commit 531eff0). Now: exit 1 with the point count in short form.
#[test]
fn sweep_steps_that_overflow_the_point_count_are_usage_errors() {
    let d = repo();
    for args in [
        &["dc", "sweep", "v1", "v4", "-1", "1", "--step", "1e-300"][..],
        &["dc", "sweep", "v1", "v4", "-1", "1", "--step", "1e-19"][..],
        &["dc", "sweep", "v1", "v4", "-1", "1", "--step", "5e-324"][..],
        &["dc", "sweep", "v1", "v4", "-1e308", "1e308", "--step", "1"][..],
    ] {
        timed(&d, args, SHORT)
            .code(1)
            .stderr_has("limit 10^7")
            .short_numbers();
    }
}

/// `op` on this generated deck sorted NaN residuals with `partial_cmp` and
/// panicked ("comparison function does not correctly implement a total
/// order", exit 101). A NaN residual is now a failed attempt: the run ends
/// with an answer (0) or "did not converge" (3).
#[test]
fn op_with_nan_residuals_does_not_panic() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("seed8.cir");
    timed(
        dir.path(),
        &[
            "gen",
            "random",
            "--nodes",
            "30",
            "--families",
            "tanh,deadzone",
            "--sources",
            "2",
            "--negative-fraction",
            "0.5",
            "--seed",
            "8",
            "-o",
            s(&f),
        ],
        SHORT,
    )
    .code(0);
    let r = timed(dir.path(), &["op", s(&f)], Duration::from_secs(120));
    assert!(
        !r.timed_out && matches!(r.code, Some(0) | Some(3)),
        "exit {:?}\n{}",
        r.code,
        r.stderr
    );
    assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
}

// ---------------------------------------------------------------------------
// Hangs

/// The transient whose Newton iteration keeps failing: the step
/// cycled between 2e-9 and 4e-8 s at t ≈ 5e-5 for ever. Now the rate
/// projection stops it: exit 3 naming the time, the node and the edge.
#[test]
fn a_crawling_transient_ends_with_exit_3() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("crawl.cir");
    std::fs::write(
        &f,
        "crawl\n.model c1 chua(ga=1e12 gb=-0.5)\n.model w1 pwl (-1,-2) (0,0) (1,2)\n\
         R4 a b c1\nR8 a b w1 m=2\nB1 a 0 I={tanh(V(a))+V(a)^3}\nI1 0 a 1m\n.end\n",
    )
    .unwrap();
    let out = dir.path().join("out.csv");
    timed(
        dir.path(),
        &["tran", s(&f), "--tstop", "1", "-o", s(&out)],
        Duration::from_secs(60),
    )
    .code(3)
    .stderr_has("crawling")
    .stderr_has("at t = ")
    .stderr_has("edge there: `r4`")
    .short_numbers();
}

/// `.options maxsteps` caps the attempted steps; the message names it.
#[test]
fn maxsteps_option_stops_the_transient() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("rc.cir");
    std::fs::write(&f, "rc\nR1 a 0 1\n.ic V(a)=1\n.options maxsteps=30\n.end\n").unwrap();
    timed(dir.path(), &["tran", s(&f), "--tstop", "10"], SHORT)
        .code(3)
        .stderr_has("step limit")
        .stderr_has("maxsteps = 30");
    std::fs::write(&f, "rc\nR1 a 0 1\n.options maxsteps=0 delmin=-1\n.end\n").unwrap();
    timed(dir.path(), &["check", s(&f)], SHORT)
        .code(2)
        .stderr_has("option `maxsteps`")
        .stderr_has("option `delmin`");
}

/// A FIFO as the netlist or as an include blocked for ever in open(2);
/// `.include /dev/zero` read until memory ran out. Now: exit 2, "not a
/// regular file", nothing opened.
#[cfg(unix)]
#[test]
fn fifos_and_devices_are_not_read() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("pipe.cir");
    let st = std::process::Command::new("mkfifo").arg(&fifo).status();
    if !st.is_ok_and(|s| s.success()) {
        eprintln!("skipped: mkfifo is not available");
        return;
    }
    timed(dir.path(), &["check", s(&fifo)], SHORT)
        .code(2)
        .stderr_has("it is a FIFO, not a regular file");
    let inc = dir.path().join("inc.cir");
    std::fs::write(&inc, "inc\n.include pipe.cir\nR1 a 0 1\n.end\n").unwrap();
    timed(dir.path(), &["op", s(&inc)], SHORT)
        .code(2)
        .stderr_has("E0003")
        .stderr_has("FIFO");
    std::fs::write(&inc, "inc\n.include /dev/zero\nR1 a 0 1\n.end\n").unwrap();
    timed(dir.path(), &["op", s(&inc)], SHORT)
        .code(2)
        .stderr_has("character device");
    timed(dir.path(), &["check", "/dev/zero"], SHORT).code(2);
}

// ---------------------------------------------------------------------------
// Resources

/// 10^6 nodes at degree 1000 is 5·10^8 edges: the generator aborted trying
/// to allocate 19 GB (SIGABRT). Now refused before allocating, no file.
#[test]
fn gen_random_refuses_what_it_cannot_hold() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("big.cir");
    timed(
        dir.path(),
        &[
            "gen",
            "random",
            "--nodes",
            "1000000",
            "--avg-degree",
            "1000",
            "-o",
            s(&f),
        ],
        SHORT,
    )
    .code(1)
    .stderr_has("500000000 edges")
    .stderr_has("limit 2 GiB");
    assert!(!f.exists());
}

/// 60 000 duplicate element names: rendering each diagnostic handed the
/// whole file to ariadne (49 s for 30 000, quadratic). Now linear and
/// bounded: 50 errors, then E0228 with the count, within 20 s.
#[test]
fn many_duplicates_are_reported_in_linear_time_and_bounded() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("dup.cir");
    let mut t = String::from("dup\n");
    for _ in 0..60_000 {
        t.push_str("R1 a 0 1\n");
    }
    t.push_str(".end\n");
    std::fs::write(&f, t).unwrap();
    let r = timed(dir.path(), &["check", s(&f)], SHORT);
    r.code(2)
        .stderr_has("E0228")
        .stderr_has("59949 more elaboration error(s)");
    assert!(r.secs < 20.0, "{:.1} s", r.secs);
    assert!(
        r.stderr.len() < 100_000,
        "{} bytes of stderr",
        r.stderr.len()
    );
}

/// 2·10^5 `.param` continuation lines: every number lower-cased the rest of
/// the card (14 s for 10^5, quadratic). Now linear: within 20 s.
#[test]
fn long_param_continuations_are_linear() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("cont.cir");
    let mut t = String::from("cont\n.param p0=1\n");
    for i in 1..=200_000 {
        t.push_str(&format!("+ p{i}=1\n"));
    }
    t.push_str("R1 a 0 {p200000}\n.end\n");
    std::fs::write(&f, t).unwrap();
    let r = timed(dir.path(), &["check", s(&f)], SHORT);
    r.code(0);
    assert!(r.secs < 20.0, "{:.1} s", r.secs);
}

/// A 20 MB bad line was echoed whole, several times (734 MB of stderr for
/// 100 MB). Now the echoed line is a 160-character window.
#[test]
fn a_huge_bad_line_is_clipped() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("long.cir");
    let t = format!(
        "long\nR1 a 0 {}\nR2 a 0 1 {}\n.end\n",
        "7".repeat(20_000_000),
        "y".repeat(10_000)
    );
    std::fs::write(&f, t).unwrap();
    let r = timed(dir.path(), &["check", s(&f)], SHORT);
    r.code(2).stderr_has("…");
    assert!(
        r.stderr.len() < 20_000,
        "{} bytes of stderr",
        r.stderr.len()
    );
    assert!(r.stdout_len < 1000);
}

/// Out-of-range values in messages were printed with `{}`: 309 digits.
#[test]
fn numbers_in_messages_are_short() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("n.cir");
    for (deck, needle) in [
        (".options reltol=1e308", "got 1e308"),
        (".model p pwl (1e308,1) (-1e308,2)\nR2 a 0 p", "(-1e308)"),
        (".model p deadzone(w=1 d=-1e308)\nR2 a 0 p", "got -1e308"),
        ("C1 a 0 -1e308", "-1e308 F"),
    ] {
        std::fs::write(&f, format!("n\nR1 a 0 1\n{deck}\n.end\n")).unwrap();
        timed(dir.path(), &["check", s(&f)], SHORT)
            .code(2)
            .stderr_has(needle)
            .short_numbers();
    }
    let net = paper("sec5.cir");
    for args in [
        &["tran", s(&net), "--reltol", "1e308"][..],
        &["tran", s(&net), "--tstop", "1", "--tstep", "1e-300"][..],
        &["gen", "random", "--nodes", "10", "--avg-degree", "1e308"][..],
    ] {
        timed(&repo(), args, SHORT).code(1).short_numbers();
    }
}

/// Found by the mutation test (seed 1, cases 3716 and 441): a tanh edge with
/// vs = 1.8e308 or a Josephson edge with ic = 1e308 at zero tension had
/// cocontent inf·0 = NaN, so `op` exited 0 and printed NaN (`null` in
/// JSON). The cocontent at v = 0 is 0.
#[test]
fn cocontent_with_huge_parameters_is_finite() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("c.cir");
    std::fs::write(
        &f,
        "c\n.model th tanh(is=1 vs=1)\n.model jj josephson(ic=1 phi=1)\n\
         R1 a b th is=1.0819 vs=1.7976931348623157e308\nR2 b c jj ic=1e308\nR3 c 0 1\nR4 a 0 1\n.end\n",
    )
    .unwrap();
    let r = run_in(dir.path(), &["op", s(&f), "--json"]);
    r.ok();
    assert!(!r.stdout.contains("null"), "{}", r.stdout);
    let j = r.json();
    assert_eq!(
        j["solution"]["cocontent"].as_f64(),
        Some(0.0),
        "{}",
        r.stdout
    );
}
