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

fn check_schema(j: &serde_json::Value, command: &str) {
    assert_eq!(j["schema_version"], 1, "{j}");
    assert_eq!(j["command"], command, "{j}");
}

/// The fields every failure document carries: `partial` (a non-empty
/// reason), `error.kind` as expected and a non-empty `error.message`.
fn check_failure(j: &serde_json::Value, command: &str, kind: &str) {
    check_schema(j, command);
    assert!(
        j["partial"].as_str().is_some_and(|p| !p.is_empty()),
        "partial: {j}"
    );
    assert_eq!(j["error"]["kind"], kind, "{j}");
    assert!(
        j["error"]["message"]
            .as_str()
            .is_some_and(|m| !m.is_empty()),
        "{j}"
    );
}

/// Rows of a CSV table, comments (`# partial: …`) and header left out.
fn csv_rows(path: &std::path::Path) -> usize {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .count()
        - 1
}

/// `tran --json` that fails mid-run still writes its document, on stdout
/// (the table goes to a file), for each way a transient stops early:
/// timestep too small and step limit (exit 3), divergence (exit 4). Each
/// names the failure and its time and counts the rows the CSV holds.
#[test]
fn tran_json_on_failures() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // √V(a) is undefined once the 1 A drain pulls V(a) below 0, at
    // t = 2 − 2 ln 2 = 0.6137 s (tests/output.rs); 2e-3 s allows for the
    // step control's last accepted step.
    std::fs::write(
        d.join("sq.cir"),
        "sqrt edge\nB1 a 0 I={sqrt(V(a))}\nI1 a 0 1\n.ic V(a)=1\n.tran 0.01 5\n.end\n",
    )
    .unwrap();
    let r = run_in(d, &["tran", "sq.cir", "-o", "sq.csv", "--json"]);
    r.code(3);
    let j = r.json();
    check_failure(&j, "tran", "step-too-small");
    let t = j["error"]["time"].as_f64().unwrap();
    assert!((t - (2.0 - 2.0 * 2f64.ln())).abs() < 2e-3, "t = {t}");
    assert_eq!(j["rows_written"], csv_rows(&d.join("sq.csv")) as u64);
    assert_eq!(j["rows_written"], 62);
    assert_eq!(j["stats"]["rows"], 62);
    assert!(j["stats"]["last_step"].as_f64().unwrap() > 0.0);

    // 20 steps cannot reach t = 50 s on a 10 ms grid.
    std::fs::write(
        d.join("lim.cir"),
        "limit\nR1 a 0 1\nC1 a 0 1\n.ic V(a)=1\n.options maxsteps=20\n.tran 0.01 50\n.end\n",
    )
    .unwrap();
    let r = run_in(d, &["tran", "lim.cir", "-o", "lim.csv", "--json"]);
    r.code(3);
    let j = r.json();
    check_failure(&j, "tran", "step-limit");
    assert_eq!(j["stats"]["steps_attempted"], 20);
    let rows = csv_rows(&d.join("lim.csv"));
    assert!(rows > 0);
    assert_eq!(j["rows_written"], rows as u64);
    let t = j["error"]["time"].as_f64().unwrap();
    assert!(t > 0.0 && t < 50.0, "t = {t}");

    let r = run_in(
        d,
        &[
            "tran",
            s(&fixture("negative-edge.cir")),
            "-o",
            "div.csv",
            "--json",
        ],
    );
    r.code(4);
    let j = r.json();
    check_failure(&j, "tran", "diverged");
    assert_eq!(j["error"]["time"], j["final_time"]);
    assert_eq!(j["rows_written"], csv_rows(&d.join("div.csv")) as u64);
    assert!(j["stats"]["accepted"].as_u64().unwrap() > 0);
    // Without -o the table is on stdout: the document goes to stderr.
    let r = run_in(d, &["tran", "sq.cir", "--json"]);
    r.code(3);
    let doc = &r.stderr[r.stderr.find('{').unwrap()..=r.stderr.rfind('}').unwrap()];
    let j: serde_json::Value = serde_json::from_str(doc).unwrap();
    check_failure(&j, "tran", "step-too-small");
}

/// Ctrl-C (SIGINT) during `tran --json`: exit 130, and the document on
/// stdout with `error.kind` "interrupted", the time it stopped and the
/// rows the CSV holds.
#[test]
fn tran_json_when_interrupted() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let child = command_in(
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
            "--json",
        ],
    )
    .stdout(std::process::Stdio::piped())
    .stderr(std::process::Stdio::piped())
    .spawn()
    .unwrap();
    // Wait until rows reach the temporary file, then interrupt.
    let _ = wait_for_temp_growth(d, 1 << 16, std::time::Duration::from_secs(60));
    send_signal(child.id(), "INT");
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(130));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    check_failure(&j, "tran", "interrupted");
    assert!(j["error"]["time"].as_f64().unwrap() > 0.0);
    assert_eq!(j["rows_written"], csv_rows(&d.join("out.csv")) as u64);
}

/// `dc sweep --json` and `dc NETLIST --json` that fail mid-sweep (√ of a
/// negative tension: no operating point once the drain reverses) write
/// the document with the points computed, their residuals and the last
/// value that converged; the CSV holds the same points.
#[test]
fn sweep_json_on_failures() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(
        d.join("sq.cir"),
        "sqrt edge\nB1 a b I={sqrt(V(a,b))}\nR1 b 0 1\nI1 a 0 -1\n.dc I1 -1 1 0.1\n.end\n",
    )
    .unwrap();
    let r = run_in(
        d,
        &[
            "dc", "sweep", "a", "b", "1", "-1", "--points", "11", "sq.cir", "-o", "s.csv", "--json",
        ],
    );
    r.code(3);
    let j = r.json();
    check_failure(&j, "dc sweep", "no-convergence");
    let n = csv_rows(&d.join("s.csv"));
    assert_eq!(j["points"], n as u64);
    assert_eq!(j["normalized_residuals"].as_array().unwrap().len(), n);
    // ζ = 1, 0.8, …, 0 converge; −0.2 does not.
    assert_eq!(n, 6);
    assert_eq!(j["error"]["value"], 0.0);

    let r = run_in(d, &["dc", "sq.cir", "-o", "dc.csv", "--json"]);
    r.code(3);
    let j = r.json();
    check_failure(&j, "dc", "no-convergence");
    let n = csv_rows(&d.join("dc.csv"));
    assert_eq!(j["points"], n as u64);
    // I1 = −1, −0.9, …, 0 (V(a,b) = I1²) converge; 0.1 has no solution.
    assert_eq!(n, 11);
    assert!(j["error"]["value"].as_f64().unwrap().abs() < 1e-12);
    assert!(j["max_normalized_residual"].as_f64().unwrap() <= 1.0);
}

/// `op --json` that fails writes an error document on stdout (exit 3):
/// no DC path with a net injection, and a deck with no operating point.
#[test]
fn op_json_on_failures() {
    let r = run(&["op", "--json", s(&fixture("floating-injection.cir"))]);
    r.code(3);
    check_failure(&r.json(), "op", "no-dc-path");
    let r = run(&["op", "--json", s(&fixture("no-dc-solution-cancelling.cir"))]);
    r.code(3);
    let j = r.json();
    check_failure(&j, "op", "no-convergence");
    assert!(!j["error"]["attempts"].as_array().unwrap().is_empty());
}

/// `dc NETLIST --json --plot`: the summary document (points, residuals,
/// the swept source) and a picture with the title, both axes' labels with
/// units and the response's legend; PNG too.
#[test]
fn dot_dc_json_and_plot() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(
        d.join("div.cir"),
        "divider\nV1 a 0 DC 1\nR1 a b 1\n.model pw power(w=1 alpha=0.5)\nR2 b c pw\nR3 c 0 2\n.dc V1 -2 5 0.5\n.end\n",
    )
    .unwrap();
    let r = run_in(
        d,
        &[
            "dc", "div.cir", "-o", "div.csv", "--json", "--plot", "div.svg",
        ],
    );
    r.ok();
    let j = r.json();
    check_schema(&j, "dc");
    assert!(j["partial"].is_null());
    assert!(j["error"].is_null());
    assert_eq!(j["source"], "v1");
    // −2 to 5 V by 0.5 V: 15 points, each within the acceptance tolerance.
    assert_eq!(j["points"], 15);
    assert_eq!(csv_rows(&d.join("div.csv")), 15);
    let res = j["normalized_residuals"].as_array().unwrap();
    assert_eq!(res.len(), 15);
    assert!(res.iter().all(|v| v.as_f64().unwrap() <= 1.0));
    assert!(j["folds"].as_array().unwrap().is_empty());
    let svg = std::fs::read_to_string(d.join("div.svg")).unwrap();
    assert!(svg.starts_with("<svg"), "{}", &svg[..svg.len().min(80)]);
    for label in [
        "sncircuit dc div.cir",
        "v1, the swept source (V)",
        "node potential (V)",
        "I(v1) (A)",
        "current through v1 from + to −",
        "cluster 1",
    ] {
        assert!(svg.contains(label), "the SVG lacks {label:?}");
    }
    let r = run_in(d, &["dc", "div.cir", "-o", "div.csv", "--plot", "div.png"]);
    r.ok();
    let png = std::fs::read(d.join("div.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    // A bad picture extension is refused before the run (exit 1).
    run_in(d, &["dc", "div.cir", "--plot", "div.pdf"]).code(1);
}
