//! Outputs people look at and reuse (issue 13) and output files that never
//! destroy what is not ours (issue 15): refusal of an output that is an
//! input, descriptors written in place, two outputs to one path, permission
//! bits, symlink chains, rows streamed as computed, partial results on
//! Ctrl-C/SIGTERM and on failures, SPICE suffixes on the command line,
//! rawfiles that ngspice reads, exported decks that ngspice runs, the JSON
//! schema, and pictures.

mod common;

use common::*;
use std::path::Path;
use std::time::{Duration, Instant};

/// Runs `sh -c SCRIPT` in `dir` with `$B` set to the binary.
fn sh(dir: &Path, script: &str) -> std::process::Output {
    std::process::Command::new("sh")
        .arg("-c")
        .arg(script)
        .env("B", BIN)
        .env("NO_COLOR", "1")
        .current_dir(dir)
        .output()
        .expect("sh runs")
}

fn mode(p: &Path) -> u32 {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(p).unwrap().permissions().mode() & 0o7777
}

fn ngspice_present() -> bool {
    std::process::Command::new("ngspice")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

macro_rules! require_ngspice {
    () => {
        if !ngspice_present() {
            eprintln!("skipping: ngspice is not installed (apt-get install ngspice)");
            return;
        }
    };
}

// ---------------------------------------------------------------------------
// Never destroy what is not ours

/// `tran net.cir -o net.cir` used to replace the netlist with its own
/// output. Refused (exit 1) by inode: as given, through a symlink, through
/// a hard link, and for an included file; the netlist is unchanged.
#[test]
fn output_that_is_an_input_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let text = std::fs::read_to_string(paper("sec5.cir")).unwrap();
    std::fs::write(d.join("net.cir"), &text).unwrap();
    std::os::unix::fs::symlink("net.cir", d.join("link.cir")).unwrap();
    std::fs::hard_link(d.join("net.cir"), d.join("hard.cir")).unwrap();
    std::fs::write(d.join("inc.cir"), "* body\n.include sub.cir\n.end\n").unwrap();
    let body: String = text
        .lines()
        .skip(1)
        .filter(|l| !l.trim_start().to_ascii_lowercase().starts_with(".end"))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(d.join("sub.cir"), &body).unwrap();
    for args in [
        &["tran", "net.cir", "--tstop", "1", "-o", "net.cir"][..],
        &["tran", "net.cir", "--tstop", "1", "-o", "link.cir"][..],
        &["tran", "net.cir", "--tstop", "1", "-o", "hard.cir"][..],
        &["tran", "net.cir", "--tstop", "1", "--plot", "net.cir"][..],
        &["tran", "inc.cir", "--tstop", "1", "-o", "sub.cir"][..],
        &["export", "--ngspice", "net.cir", "-o", "net.cir"][..],
        &[
            "dc", "sweep", "v1", "v4", "-1", "1", "net.cir", "-o", "net.cir",
        ][..],
        &["plot", "net.cir", "-o", "net.cir"][..],
    ] {
        let r = run_in(d, args);
        assert!(
            r.code == 1 || r.code == 2,
            "`{}` exited {}: {}",
            args.join(" "),
            r.code,
            r.stderr
        );
        assert_eq!(std::fs::read_to_string(d.join("net.cir")).unwrap(), text);
        assert_eq!(std::fs::read_to_string(d.join("sub.cir")).unwrap(), body);
    }
    // The refusal names the input (the plot case fails on the extension first).
    run_in(d, &["tran", "net.cir", "-o", "hard.cir"])
        .code(1)
        .stderr_has("is the input");
    run_in(d, &["tran", "inc.cir", "-o", "sub.cir"])
        .code(1)
        .stderr_has("is the input");
    assert!(temp_files(d).is_empty());
}

/// `-o /dev/stdout >> run.log` used to rename a temporary file over
/// run.log. Descriptors are written in place: the log keeps its earlier
/// lines and gets the output appended.
#[test]
fn dev_stdout_and_dev_fd_are_written_in_place() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("run.log"), "earlier line\n").unwrap();
    let net = paper("sec5.cir");
    let o = sh(
        d,
        &format!(
            "\"$B\" -q tran {} --tstop 1 -o /dev/stdout >> run.log && \"$B\" gen paper-cocontent -o /dev/fd/1 >> run.log && \"$B\" -q tran {} --tstop 1 -o /dev/fd/3 3>> run.log",
            s(&net),
            s(&net)
        ),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let log = std::fs::read_to_string(d.join("run.log")).unwrap();
    assert!(
        log.starts_with("earlier line\ntime,V(v1)"),
        "{}",
        &log[..200.min(log.len())]
    );
    assert!(log.contains(".end\n"), "the gen output was not appended");
    assert_eq!(log.matches("time,V(v1)").count(), 2);
    assert!(std::fs::symlink_metadata(d.join("run.log"))
        .unwrap()
        .is_file());
    assert_eq!(listing(d), vec!["run.log".to_string()]);
}

/// Two outputs to one file: the second would silently overwrite the first.
#[test]
fn two_outputs_to_one_path_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::os::unix::fs::symlink("x", d.join("y")).unwrap();
    for args in [
        &[
            "dc",
            "sweep",
            "v1",
            "v4",
            "-1",
            "1",
            "--emit-model",
            "fe",
            "--model-file",
            "x",
            "-o",
            "x",
        ][..],
        &[
            "dc",
            "sweep",
            "v1",
            "v4",
            "-1",
            "1",
            "--emit-model",
            "fe",
            "--model-file",
            "./x",
            "-o",
            "x",
        ][..],
        &[
            "dc",
            "sweep",
            "v1",
            "v4",
            "-1",
            "1",
            "--emit-model",
            "fe",
            "--model-file",
            "y",
            "-o",
            "x",
        ][..],
        &[
            "dc",
            "sweep",
            "v1",
            "v4",
            "-1",
            "1",
            "--emit-model",
            "x",
            "-o",
            "x.model",
        ][..],
        &[
            "dc", "sweep", "v1", "v4", "-1", "1", "--plot", "x.svg", "-o", "x.svg",
        ][..],
        &[
            "tran",
            s(&paper("sec5.cir")),
            "--plot",
            "x.svg",
            "-o",
            "x.svg",
        ][..],
    ] {
        run_in(d, args).code(1).stderr_has("are the same file");
        let mut l = listing(d);
        l.retain(|n| n != "y");
        assert!(l.is_empty(), "`{}` wrote {l:?}", args.join(" "));
    }
}

/// The temporary file has a random name created with O_EXCL: a symlink
/// planted at any name the old scheme (`.NAME.PID.tmp`) could predict is not
/// followed. The child's PID cannot be known in advance, so this plants
/// links for the next 400 PIDs (the old scheme would then almost surely
/// have hit one); `out::tests::planted_link_at_the_old_temporary_name`
/// checks the exact old name in-process.
#[test]
fn planted_symlinks_at_temporary_names_are_not_followed() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("victim"), "precious\n").unwrap();
    let me = std::process::id();
    for pid in me..me + 400 {
        std::os::unix::fs::symlink("victim", d.join(format!(".out.csv.{pid}.tmp"))).unwrap();
    }
    run_in(
        d,
        &[
            "-q",
            "tran",
            s(&paper("sec5.cir")),
            "--tstop",
            "1",
            "-o",
            "out.csv",
        ],
    )
    .ok();
    assert_eq!(
        std::fs::read_to_string(d.join("victim")).unwrap(),
        "precious\n"
    );
    assert!(std::fs::read_to_string(d.join("out.csv"))
        .unwrap()
        .starts_with("time,"));
    assert_eq!(listing(d).len(), 2 + 400);
}

/// The target's permission bits survive the rename; a new file gets
/// 0666 & !umask like any other tool's output.
#[test]
fn permission_bits_are_kept() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    use std::os::unix::fs::PermissionsExt;
    std::fs::write(d.join("kept.csv"), "old\n").unwrap();
    std::fs::set_permissions(d.join("kept.csv"), std::fs::Permissions::from_mode(0o640)).unwrap();
    let net = paper("sec5.cir");
    let o = sh(
        d,
        &format!(
            "umask 022 && \"$B\" -q tran {0} --tstop 1 -o kept.csv && \"$B\" -q tran {0} --tstop 1 -o new.csv && \"$B\" -q dc sweep v1 v4 -1 1 --emit-model fe -o new2.csv",
            s(&net)
        ),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(mode(&d.join("kept.csv")), 0o640);
    assert_eq!(mode(&d.join("new.csv")), 0o644);
    assert_eq!(mode(&d.join("new2.csv")), 0o644);
    assert_eq!(mode(&d.join("fe.model")), 0o644);
    assert!(std::fs::read_to_string(d.join("kept.csv"))
        .unwrap()
        .starts_with("time,"));
}

/// a → b → c with c missing: the output creates c; a and b stay links.
#[test]
fn dangling_symlink_chain_keeps_its_links() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("sub")).unwrap();
    std::os::unix::fs::symlink("b", d.join("a")).unwrap();
    std::os::unix::fs::symlink("sub/c", d.join("b")).unwrap();
    run_in(
        d,
        &[
            "-q",
            "tran",
            s(&paper("sec5.cir")),
            "--tstop",
            "1",
            "-o",
            "a",
        ],
    )
    .ok();
    for l in ["a", "b"] {
        assert!(
            std::fs::symlink_metadata(d.join(l))
                .unwrap()
                .file_type()
                .is_symlink(),
            "{l} became a regular file"
        );
    }
    assert!(std::fs::read_to_string(d.join("sub/c"))
        .unwrap()
        .starts_with("time,"));
    assert!(temp_files(d).is_empty() && temp_files(&d.join("sub")).is_empty());
}

// ---------------------------------------------------------------------------
// Long runs: streaming, interrupts, partial results

/// A transient of the section V network out to t = 10^6 s on a 0.01 s grid
/// (10^8 rows) runs for hours; rows must reach the disk while it runs, and
/// SIGINT or SIGTERM must end it with exit 130, the rows so far committed
/// to the output and marked partial, and no temporary file left.
#[test]
fn sigint_and_sigterm_write_partial_results_and_exit_130() {
    for sig in ["INT", "TERM"] {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let mut child = command_in(
            d,
            &[
                "tran",
                s(&paper("sec5.cir")),
                "--tstop",
                "1e6",
                "--tstep",
                "0.01",
                "-o",
                "out.csv",
            ],
        )
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
        // Streaming: the temporary file grows before the run ends.
        let grown = wait_for_temp_growth(d, 4 << 20, Duration::from_secs(60));
        assert!(grown, "no rows reached the disk within 60 s");
        assert!(child.try_wait().unwrap().is_none(), "the run ended early");
        send_signal(child.id(), sig);
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(130), "SIG{sig}: {err}");
        assert!(err.contains("interrupted at t ="), "{err}");
        let text = std::fs::read_to_string(d.join("out.csv")).unwrap();
        let last = text.lines().last().unwrap();
        assert!(last.starts_with("# partial: interrupted at t = "), "{last}");
        // Every row before the marker is complete and on the 0.01 s grid.
        let body: String = text
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(|l| format!("{l}\n"))
            .collect();
        let csv = Csv::parse(&body);
        assert!(csv.rows.len() > 1000, "{} rows", csv.rows.len());
        for (k, r) in csv.rows.iter().enumerate() {
            assert!(
                (r[0] - k as f64 * 0.01).abs() < 1e-9 * (1.0 + r[0]),
                "row {k}: t = {}",
                r[0]
            );
        }
        assert!(temp_files(d).is_empty(), "{:?}", listing(d));
    }
}

/// A transient that fails mid-run (exit 3, timestep too small: the edge
/// current √V(a) is undefined once the 1 A drain pulls V(a) below 0)
/// writes the rows computed before,
/// marked partial; the diverging network (exit 4) likewise.
#[test]
fn failures_mid_run_write_partial_results() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(
        d.join("sq.cir"),
        "sqrt edge\nB1 a 0 I={sqrt(V(a))}\nI1 a 0 1\n.ic V(a)=1\n.tran 0.01 5\n.end\n",
    )
    .unwrap();
    let r = run_in(d, &["tran", "sq.cir", "-o", "sq.csv"]);
    r.code(3).stderr_has("marked partial");
    let text = std::fs::read_to_string(d.join("sq.csv")).unwrap();
    let last = text.lines().last().unwrap();
    assert!(
        last.starts_with("# partial: timestep too small at t = "),
        "{last}"
    );
    // C·dV/dt = −1 − √V with C = 1 F, V(0) = 1: V reaches 0 at
    // t = ∫₀¹ dV/(1+√V) = 2 − 2 ln 2 = 0.6137 s (the step there fails);
    // 2e-3 s allows for the step-size control's last accepted step.
    let t_fail: f64 = last
        .trim_start_matches("# partial: timestep too small at t = ")
        .parse()
        .unwrap();
    assert!(
        (t_fail - (2.0 - 2.0 * 2f64.ln())).abs() < 2e-3,
        "t = {t_fail}"
    );
    let rows = text.lines().filter(|l| !l.starts_with('#')).count() - 1;
    assert_eq!(rows, 62, "rows at t = 0, 0.01, …, 0.61");

    let r = run_in(
        d,
        &[
            "tran",
            s(&fixture("negative-edge.cir")),
            "-o",
            "div.raw",
            "--raw-format",
            "ascii",
        ],
    );
    r.code(4);
    let raw = std::fs::read_to_string(d.join("div.raw")).unwrap();
    assert!(
        raw.lines()
            .next()
            .unwrap()
            .contains("(partial: diverged at t = "),
        "{}",
        raw.lines().next().unwrap()
    );
    assert!(temp_files(d).is_empty());
}

/// Output paths are checked before any work: a missing directory, a bad
/// picture extension, fail at once (the 10^6-s transient would run for hours).
#[test]
fn output_paths_are_checked_before_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let net = paper("sec5.cir");
    let long = ["tran", s(&net), "--tstop", "1e6", "--tstep", "0.01"];
    for (extra, code, msg) in [
        (&["-o", "nodir/x.csv"][..], 2, "does not exist"),
        (
            &["-o", "x.csv", "--plot", "nodir/x.svg"][..],
            2,
            "does not exist",
        ),
        (&["-o", "x.csv", "--plot", "x.jpg"][..], 1, ".svg or .png"),
    ] {
        let t = Instant::now();
        let mut args = long.to_vec();
        args.extend_from_slice(extra);
        run_in(d, &args).code(code).stderr_has(msg);
        assert!(
            t.elapsed() < Duration::from_secs(10),
            "{extra:?} took {:?}",
            t.elapsed()
        );
    }
    assert!(listing(d).is_empty(), "{:?}", listing(d));
}

/// No progress bar in a pipe (stderr is piped here): the summary only.
#[test]
fn no_progress_bar_in_a_pipe() {
    let r = run(&[
        "tran",
        s(&paper("sec5.cir")),
        "--tstop",
        "5",
        "-o",
        "/dev/null",
    ]);
    r.ok();
    assert!(
        !r.stderr.contains("ETA") && !r.stderr.contains('\r'),
        "{}",
        r.stderr
    );
}

/// On a terminal (a pty from `script`), the bar appears on stderr, and
/// never with --quiet.
#[test]
fn progress_bar_on_a_terminal_only_without_quiet() {
    let has_script = std::process::Command::new("script")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !has_script {
        eprintln!("skipping: `script` (util-linux) is not installed");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cmd = |q: &str| {
        format!(
            "script -qec '\"$B\" {q} tran {} --tstop 2000 --tstep 0.01 -o out.csv' /dev/null",
            s(&paper("sec5.cir"))
        )
    };
    let o = sh(d, &cmd(""));
    let tty = String::from_utf8_lossy(&o.stdout);
    assert!(
        tty.contains("ETA"),
        "no progress bar on the terminal:\n{tty}"
    );
    let o = sh(d, &cmd("-q"));
    let tty = String::from_utf8_lossy(&o.stdout);
    assert!(!tty.contains("ETA"), "a bar despite --quiet:\n{tty}");
}

// ---------------------------------------------------------------------------
// Numbers on the command line

/// SPICE suffixes as in the netlist (`10m`, `1k`, `1u`), and negative
/// values without `=`: each spelling gives the same bytes as the plain one.
#[test]
fn command_line_numbers_take_spice_suffixes() {
    let net = paper("sec5.cir");
    let a = run(&[
        "-q",
        "tran",
        s(&net),
        "--tstop",
        "2",
        "--tstep",
        "10m",
        "--reltol",
        "1u",
    ]);
    let b = run(&[
        "-q",
        "tran",
        s(&net),
        "--tstop",
        "2",
        "--tstep",
        "0.01",
        "--reltol",
        "1e-6",
    ]);
    a.ok();
    assert_eq!(a.stdout, b.stdout);
    assert_eq!(Csv::parse(&a.stdout).rows.len(), 201);
    let c = run(&[
        "-q", "dc", "sweep", "v1", "v4", "-1k", "1k", "--step", "500",
    ]);
    let e = run(&[
        "-q", "dc", "sweep", "v1", "v4", "-1000", "1000", "--step", "500",
    ]);
    c.ok();
    assert_eq!(c.stdout, e.stdout);
    assert_eq!(
        Csv::parse(&c.stdout).column("zeta"),
        vec![-1000.0, -500.0, 0.0, 500.0, 1000.0]
    );
    // Negative values reach the range checks (not clap's "unexpected argument").
    run(&["tran", s(&net), "--tstop", "-1"])
        .code(1)
        .stderr_has("must be a positive number");
    // Letters after a number are units, as in the netlist (`10x` is 10);
    // no number at all is a usage error that lists the suffixes.
    run(&["tran", s(&net), "--tstop", "ten"])
        .code(1)
        .stderr_has("SPICE suffixes");
}

// ---------------------------------------------------------------------------
// Files other tools read

fn parse_print(out: &str, vec: &str) -> Vec<f64> {
    // ngspice's `print` table: "Index   v(a) ..." header, then "k\tvalue".
    let mut v = Vec::new();
    let mut on = false;
    for l in out.lines() {
        if l.starts_with("Index") {
            on = l.split_whitespace().nth(1) == Some(vec);
            continue;
        }
        if on {
            let f: Vec<&str> = l.split_whitespace().collect();
            if f.len() == 2 && f[0].parse::<usize>().is_ok() {
                v.push(f[1].parse().unwrap());
            }
        }
    }
    v
}

/// ngspice's own `load` reads the rawfiles (binary and ASCII) and prints
/// the same numbers as the CSV: to 1e-15 relative, the 16 digits ngspice's
/// `print` shows with numdgt=16 (the files hold the exact doubles).
#[test]
fn ngspice_loads_the_rawfiles_with_the_csv_numbers() {
    require_ngspice!();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let net = paper("sec5.cir");
    run_in(d, &["-q", "tran", s(&net), "--tstop", "2", "-o", "t.csv"]).ok();
    run_in(d, &["-q", "tran", s(&net), "--tstop", "2", "-o", "b.raw"]).ok();
    run_in(
        d,
        &[
            "-q",
            "tran",
            s(&net),
            "--tstop",
            "2",
            "-o",
            "a.raw",
            "--raw-format",
            "ascii",
        ],
    )
    .ok();
    run_in(
        d,
        &[
            "-q", "dc", "sweep", "v1", "v4", "-10", "10", "--points", "21", "-o", "s.csv",
        ],
    )
    .ok();
    run_in(
        d,
        &[
            "-q", "dc", "sweep", "v1", "v4", "-10", "10", "--points", "21", "-o", "s.raw",
        ],
    )
    .ok();
    let csv = Csv::read(&d.join("t.csv"));
    let sw = Csv::read(&d.join("s.csv"));
    for (file, vecs, table) in [
        ("b.raw", ["v(v1)", "v(v4)"], &csv),
        ("a.raw", ["v(v1)", "v(v4)"], &csv),
        ("s.raw", ["zeta", "mu"], &sw),
    ] {
        std::fs::write(
            d.join("load.cir"),
            format!(
                "load test\n.control\nset numdgt=16\nset width=200\nset height=100000\nload {file}\nprint {}\nprint {}\n.endc\n.end\n",
                vecs[0], vecs[1]
            ),
        )
        .unwrap();
        let o = std::process::Command::new("ngspice")
            .args(["-b", "load.cir"])
            .current_dir(d)
            .output()
            .unwrap();
        let out =
            String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr);
        assert!(!out.to_lowercase().contains("error"), "{file}: {out}");
        for (k, v) in vecs.iter().enumerate() {
            let got = parse_print(&out, v);
            let col = match *v {
                "zeta" => "zeta".to_string(),
                "mu" => "mu".to_string(),
                _ => table.header[1 + if k == 0 { 0 } else { 3 }].clone(),
            };
            let want = table.column(&col);
            assert_eq!(got.len(), want.len(), "{file} {v}: {out}");
            for (g, w) in got.iter().zip(&want) {
                assert!(
                    (g - w).abs() <= 1e-15 * w.abs().max(1e-300) + 1e-300,
                    "{file} {v}: {g} vs {w}"
                );
            }
        }
    }
}

/// `export --ngspice` writes a deck that `ngspice -b` runs to completion and
/// that prints the transient: the section V network (linearised, as the
/// header says) reaches the paper's agreement value 2 V at t = 40 s.
#[test]
fn exported_deck_runs_in_ngspice_batch_mode_and_prints() {
    require_ngspice!();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    run_in(
        d,
        &[
            "export",
            "--ngspice",
            s(&paper("sec5.cir")),
            "-o",
            "s5.cir",
            "--linearize",
            "1e-6",
        ],
    )
    .ok();
    let deck = std::fs::read_to_string(d.join("s5.cir")).unwrap();
    assert!(deck.contains("linearised for |v| < 1e-6"), "{deck}");
    assert!(deck.contains(".print tran v(v1)"), "{deck}");
    let o = std::process::Command::new("ngspice")
        .args(["-b", "s5.cir"])
        .current_dir(d)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    // `.print tran` tables: "Index time v(v1) v(v2) v(v3)", rows "k t v1 v2 v3".
    let mut last: Option<Vec<f64>> = None;
    let mut on = false;
    for l in out.lines() {
        if l.starts_with("Index") {
            on = l.contains("v(v1)");
            continue;
        }
        let f: Vec<&str> = l.split_whitespace().collect();
        if on && f.len() >= 3 && f[0].parse::<usize>().is_ok() {
            last = Some(f[1..].iter().map(|x| x.parse().unwrap()).collect());
        }
    }
    let f = last.unwrap_or_else(|| panic!("no printed v(v1) rows:\n{out}"));
    assert!((f[0] - 40.0).abs() < 1e-9, "last time {}", f[0]);
    assert!(
        (f[1] - 2.0).abs() < 1e-3,
        "v1(40) = {} (the paper: agreement at 2 V)",
        f[1]
    );
    // A deck without an analysis gets .op, said in the header.
    std::fs::write(d.join("na.cir"), "no analysis\nR1 a 0 1\nI1 0 a 1\n.end\n").unwrap();
    run_in(d, &["export", "--ngspice", "na.cir", "-o", "na-ng.cir"]).ok();
    let deck = std::fs::read_to_string(d.join("na-ng.cir")).unwrap();
    assert!(deck.contains(".op added"), "{deck}");
    let o = std::process::Command::new("ngspice")
        .args(["-b", "na-ng.cir"])
        .current_dir(d)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    // V(a) = I·R = 1 V.
    let line = out
        .lines()
        .find(|l| l.trim_start().starts_with("a "))
        .unwrap_or_else(|| panic!("{out}"));
    let v: f64 = line.split_whitespace().nth(1).unwrap().parse().unwrap();
    assert!((v - 1.0).abs() < 1e-9, "{line}");
}

// ---------------------------------------------------------------------------
// JSON: one versioned schema (docs/output.md)

fn check_schema(j: &serde_json::Value, command: &str) {
    assert_eq!(j["schema_version"], 1, "{j}");
    assert_eq!(j["command"], command, "{j}");
}

#[test]
fn json_schema_of_tran() {
    let dir = tempfile::tempdir().unwrap();
    let r = run_in(
        dir.path(),
        &[
            "tran",
            s(&paper("sec5.cir")),
            "--tstop",
            "2",
            "-o",
            "t.csv",
            "--json",
        ],
    );
    r.ok();
    let j = r.json();
    check_schema(&j, "tran");
    assert_eq!(j["output"], "t.csv");
    assert!(j["partial"].is_null());
    let rows = std::fs::read_to_string(dir.path().join("t.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    assert_eq!(j["rows_written"], rows as u64);
    assert_eq!(rows, 201);
    for k in [
        "final_potentials",
        "clusters",
        "agreement",
        "stop",
        "stats",
        "charge_drift_relative",
    ] {
        assert!(!j[k].is_null(), "tran JSON lacks {k}: {j}");
    }
}

#[test]
fn json_schema_of_dc_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let r = run_in(
        dir.path(),
        &[
            "dc", "sweep", "v1", "v4", "-1", "1", "--points", "11", "-o", "s.csv", "--json",
        ],
    );
    r.ok();
    let j = r.json();
    check_schema(&j, "dc sweep");
    assert_eq!(j["points"], 11);
    assert!(j["partial"].is_null());
    assert!(j["folds"].is_array());
}

#[test]
fn json_schema_of_op_and_check() {
    let r = run(&["op", "--json", s(&paper("cocontent.cir"))]);
    r.ok();
    check_schema(&r.json(), "op");
    let r = run(&["check", "--json", s(&paper("cocontent.cir"))]);
    r.ok();
    check_schema(&r.json(), "check");
}

/// The partial run's JSON says why (interrupted runs: see the SIGINT test;
/// the diverging network here).
#[test]
fn json_marks_a_partial_run() {
    let dir = tempfile::tempdir().unwrap();
    let r = run_in(
        dir.path(),
        &[
            "tran",
            s(&fixture("negative-edge.cir")),
            "-o",
            "d.csv",
            "--json",
        ],
    );
    r.code(4);
    let j = r.json();
    check_schema(&j, "tran");
    assert!(
        j["partial"]
            .as_str()
            .unwrap()
            .starts_with("diverged at t = "),
        "{j}"
    );
}

// ---------------------------------------------------------------------------
// Pictures

/// `--plot` and `sncircuit plot` write PNG and SVG; the SVG's text carries
/// the axis labels with units, the agreement value of the section V network
/// (2 V, the paper's Fig. 6) and, for the sweep, the labelled curve.
#[test]
fn plots_of_tran_and_sweep_and_replots() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let net = paper("sec5.cir");
    run_in(
        d,
        &["-q", "tran", s(&net), "-o", "t.csv", "--plot", "t.svg"],
    )
    .ok();
    let svg = std::fs::read_to_string(d.join("t.svg")).unwrap();
    assert!(svg.contains("time t (s)") && svg.contains("node potential y (V)"));
    assert!(
        svg.contains("agreement: all 11 nodes → 2 V"),
        "no agreement label"
    );
    run_in(
        d,
        &["-q", "tran", s(&net), "-o", "t.raw", "--plot", "t.png"],
    )
    .ok();
    let png = std::fs::read(d.join("t.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    // Re-plots of the CSV and of the rawfile say the same about clusters.
    for input in ["t.csv", "t.raw"] {
        run_in(d, &["plot", input, "-o", "re.svg", "--cluster-tol", "1e-6"]).ok();
        let re = std::fs::read_to_string(d.join("re.svg")).unwrap();
        assert!(re.contains("agreement: all 11 nodes → 2 V"), "{input}");
    }
    run_in(d, &["plot", "t.csv"]).ok();
    assert!(d.join("t.svg").exists());
    run_in(
        d,
        &[
            "-q", "dc", "sweep", "v1", "v4", "-10", "10", "-o", "s.csv", "--plot", "s.png",
        ],
    )
    .ok();
    assert_eq!(&std::fs::read(d.join("s.png")).unwrap()[1..4], b"PNG");
    run_in(d, &["plot", "s.csv", "-o", "s.svg"]).ok();
    let svg = std::fs::read_to_string(d.join("s.svg")).unwrap();
    assert!(svg.contains("flow into the two-terminal network"));
    // A fold is marked: the tunnel-diode fixture folds.
    run_in(
        d,
        &[
            "-q",
            "dc",
            "sweep",
            "p",
            "q",
            "0",
            "2",
            s(&fixture("tunnel-fold.cir")),
            "--points",
            "101",
            "-o",
            "f.csv",
            "--plot",
            "f.svg",
        ],
    )
    .ok();
    let svg = std::fs::read_to_string(d.join("f.svg")).unwrap();
    assert!(
        svg.contains("fold points (2)") || svg.contains("fold points (1)"),
        "no fold legend"
    );
    assert!(svg.contains("fold ζ = "));
    assert!(temp_files(d).is_empty());
}

/// 100+ traces stay readable: 120 nodes in clusters get one legend entry
/// per cluster, not one per node.
#[test]
fn plot_of_many_traces_labels_clusters() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    run_in(
        d,
        &[
            "gen", "random", "--nodes", "120", "--seed", "3", "-o", "r.cir",
        ],
    )
    .ok();
    run_in(
        d,
        &[
            "-q", "tran", "r.cir", "--tstop", "5", "-o", "r.csv", "--plot", "r.svg",
        ],
    )
    .ok();
    let svg = std::fs::read_to_string(d.join("r.svg")).unwrap();
    // No node name appears as a legend entry of its own.
    let entries = svg.matches("cluster ").count() + svg.matches("agreement").count();
    assert!((1..=12).contains(&entries), "{entries} legend entries");
}

/// A sweep keeps its points until the end; SIGINT still ends it with exit
/// 130 and the points so far written, marked partial.
#[test]
fn sigint_during_a_sweep_writes_the_points_so_far() {
    // A signal that arrives before the sweep loop starts (while the netlist
    // is read and the first operating point solved) exits at once with no
    // output, as documented; on a loaded machine 3 s may not reach the loop,
    // so the wait grows until the run is caught inside it.
    let mut caught = None;
    for wait in [3, 8, 20] {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let child = command_in(
            d,
            &[
                "dc", "sweep", "v1", "v4", "-100", "100", "--points", "5000000", "-o", "s.csv",
            ],
        )
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
        std::thread::sleep(Duration::from_secs(wait));
        send_signal(child.id(), "INT");
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert_eq!(out.status.code(), Some(130), "{err}");
        if let Ok(text) = std::fs::read_to_string(d.join("s.csv")) {
            assert!(temp_files(d).is_empty());
            caught = Some(text);
            break;
        }
        // Stopped before the loop: nothing may be left behind.
        assert!(listing(d).is_empty(), "{:?}", listing(d));
    }
    let text = caught.expect("a 20 s wait still did not reach the sweep loop");
    let last = text.lines().last().unwrap();
    let n: usize = last
        .strip_prefix("# partial: interrupted after ")
        .and_then(|r| r.strip_suffix(" points"))
        .unwrap_or_else(|| panic!("{last}"))
        .parse()
        .unwrap();
    let csv = Csv::parse(&text);
    assert_eq!(csv.rows.len(), n);
    assert!((1..5_000_000).contains(&n), "{n} points");
    // The points are the grid's first n: ζ_k = −100 + k·200/(5·10⁶ − 1).
    let z = csv.column("zeta");
    for (k, v) in z.iter().enumerate().step_by(97) {
        let want = -100.0 + k as f64 * 200.0 / 4_999_999.0;
        assert!((v - want).abs() < 1e-9, "zeta[{k}] = {v}");
    }
}

/// A rawfile to something that cannot seek (a FIFO named *.raw) is held
/// in memory and written whole, with the right point count.
#[test]
fn rawfile_to_a_fifo_has_its_point_count() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let fifo = d.join("p.raw");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status();
    if !made.map(|s| s.success()).unwrap_or(false) {
        eprintln!("skipping: mkfifo is not available");
        return;
    }
    let f2 = fifo.clone();
    let reader = std::thread::spawn(move || std::fs::read(f2).unwrap());
    run_in(
        d,
        &[
            "-q",
            "tran",
            s(&paper("sec5.cir")),
            "--tstop",
            "2",
            "-o",
            "p.raw",
            "--raw-format",
            "ascii",
        ],
    )
    .ok();
    let bytes = reader.join().unwrap();
    let text = String::from_utf8(bytes).unwrap();
    assert!(text.contains("\nNo. Points: 201\n"), "{}", &text[..300]);
    // 201 points of 12 variables: 201 index lines.
    assert_eq!(
        text.lines()
            .filter(|l| l.starts_with(' ') && l.contains('\t'))
            .count(),
        201
    );
}
