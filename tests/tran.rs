//! End-to-end tests of `sncircuit tran`: the paper's section V network and
//! Example 1, the command-line overrides, and divergence (exit 4).

mod common;

use common::*;

const SEC5_IC: [f64; 11] = [
    20.0, 4.0, -14.0, -22.0, 3.0, 8.0, 15.0, 13.0, 6.0, 1.0, -12.0,
];

fn sec5_header() -> Vec<String> {
    let mut h = vec!["time".to_string()];
    h.extend((1..=11).map(|k| format!("V(v{k})")));
    h
}

#[track_caller]
fn clusters(v: &serde_json::Value) -> Vec<(Vec<String>, f64)> {
    let mut c: Vec<(Vec<String>, f64)> = v["clusters"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let mut nodes: Vec<String> = c["nodes"]
                .as_array()
                .unwrap()
                .iter()
                .map(|n| n.as_str().unwrap().to_string())
                .collect();
            nodes.sort();
            (nodes, c["value"].as_f64().unwrap())
        })
        .collect();
    c.sort_by(|a, b| a.0.cmp(&b.0));
    c
}

#[test]
fn sec5_reaches_agreement_at_2() {
    let dir = tempfile::tempdir().unwrap();
    let sec5 = paper("sec5.cir");
    let r = run_in(dir.path(), &["tran", s(&sec5), "-o", "out.csv", "--json"]);
    r.ok();
    // With -o, the JSON summary is on stdout.
    let v = r.json();
    assert_eq!(v["stop"]["kind"], "completed");
    assert_eq!(v["tstop"].as_f64(), Some(40.0));
    approx::assert_relative_eq!(
        v["final_time"].as_f64().unwrap(),
        40.0,
        max_relative = 1e-12
    );
    assert_eq!(v["agreement"], true);
    assert_eq!(v["steady_state"], true);
    assert_eq!(v["initial_state"], "initial conditions");
    let c = clusters(&v);
    assert_eq!(c.len(), 1, "{c:?}");
    assert_eq!(c[0].0.len(), 11);
    approx::assert_abs_diff_eq!(c[0].1, 2.0, epsilon = 1e-6);
    // The network is floating: Σ C·y = 22 is conserved.
    approx::assert_relative_eq!(v["charge_initial"].as_f64().unwrap(), 22.0);
    approx::assert_relative_eq!(
        v["charge_final"].as_f64().unwrap(),
        22.0,
        max_relative = 1e-12
    );
    for (k, p) in v["final_potentials"].as_array().unwrap().iter().enumerate() {
        assert_eq!(p[0], format!("v{}", k + 1));
        approx::assert_abs_diff_eq!(p[1].as_f64().unwrap(), 2.0, epsilon = 1e-6);
    }

    let csv = Csv::read(&dir.path().join("out.csv"));
    assert_eq!(csv.header, sec5_header());
    // Output every 0.01 s from 0 to 40.
    assert_eq!(csv.rows.len(), 4001);
    assert_eq!(csv.rows[0][1..], SEC5_IC);
    for (k, row) in csv.rows.iter().enumerate() {
        approx::assert_abs_diff_eq!(row[0], 0.01 * k as f64, epsilon = 1e-9);
        let sum: f64 = row[1..].iter().sum();
        approx::assert_abs_diff_eq!(sum, 22.0, epsilon = 1e-9);
    }
    // A positive network: max_i y_i never rises and min_i y_i never falls,
    // up to the integrator's tolerance (trtol·reltol·|y| = 7·1e-6·2 per step;
    // the finite-time edges overshoot slightly at consensus, t ≈ 12.5).
    let (mut hi_so_far, mut lo_so_far) = (f64::MAX, f64::MIN);
    for r in &csv.rows {
        let hi = r[1..].iter().cloned().fold(f64::MIN, f64::max);
        let lo = r[1..].iter().cloned().fold(f64::MAX, f64::min);
        assert!(
            hi <= hi_so_far + 3e-5 && lo >= lo_so_far - 3e-5,
            "t = {}: max {hi} (was {hi_so_far}), min {lo} (was {lo_so_far})",
            r[0]
        );
        hi_so_far = hi_so_far.min(hi);
        lo_so_far = lo_so_far.max(lo);
    }
    let last = csv.rows.last().unwrap();
    for y in &last[1..] {
        approx::assert_abs_diff_eq!(*y, 2.0, epsilon = 1e-6);
    }
}

#[test]
fn sec5_text_summary_and_stdout_csv() {
    // Without -o: the CSV on stdout, the summary on stderr.
    let r = run(&[
        "tran",
        "netlists/paper/sec5.cir",
        "--tstop",
        "2",
        "--tstep",
        "0.5",
    ]);
    r.ok();
    let csv = Csv::parse(&r.stdout);
    assert_eq!(csv.header, sec5_header());
    assert_eq!(csv.column("time"), [0.0, 0.5, 1.0, 1.5, 2.0]);
    r.stderr_has("transient of netlists/paper/sec5.cir");
    r.stderr_has("completed");
    // --json without -o: JSON on stderr, CSV still on stdout.
    let j = run(&["tran", "netlists/paper/sec5.cir", "--tstop", "2", "--json"]);
    j.ok();
    let v: serde_json::Value = serde_json::from_str(&j.stderr).expect("JSON on stderr");
    approx::assert_relative_eq!(v["final_time"].as_f64().unwrap(), 2.0);
    assert_eq!(Csv::parse(&j.stdout).header, sec5_header());
    // `-o -` is standard output: the CSV alone there, the JSON on stderr.
    let d = run(&[
        "tran",
        "netlists/paper/sec5.cir",
        "--tstop",
        "2",
        "-o",
        "-",
        "--json",
    ]);
    d.ok();
    assert_eq!(Csv::parse(&d.stdout).header, sec5_header());
    let v: serde_json::Value = serde_json::from_str(&d.stderr).expect("JSON on stderr");
    approx::assert_relative_eq!(v["final_time"].as_f64().unwrap(), 2.0);
    // -q: no summary.
    let q = run(&["-q", "tran", "netlists/paper/sec5.cir", "--tstop", "1"]);
    q.ok();
    assert!(q.stderr.is_empty(), "{}", q.stderr);
}

#[test]
fn nodes_restricts_columns() {
    let dir = tempfile::tempdir().unwrap();
    let full = run_in(
        dir.path(),
        &[
            "-q",
            "tran",
            s(&paper("sec5.cir")),
            "--tstop",
            "5",
            "-o",
            "all.csv",
        ],
    );
    full.ok();
    run_in(
        dir.path(),
        &[
            "-q",
            "tran",
            s(&paper("sec5.cir")),
            "--tstop",
            "5",
            "-o",
            "two.csv",
            "--nodes",
            "v1,v4",
        ],
    )
    .ok();
    let all = Csv::read(&dir.path().join("all.csv"));
    let two = Csv::read(&dir.path().join("two.csv"));
    assert_eq!(two.header, ["time", "V(v1)", "V(v4)"]);
    assert_eq!(two.rows.len(), all.rows.len());
    for (a, b) in all.rows.iter().zip(&two.rows) {
        assert_eq!(a[0], b[0]);
        assert!(rel(a[1], b[1], 1e-9) < 1e-9 && rel(a[4], b[2], 1e-9) < 1e-9);
    }
    run(&["tran", "netlists/paper/sec5.cir", "--nodes", "zz"]).code(2);
}

#[test]
fn ic_overrides_the_netlist() {
    let dir = tempfile::tempdir().unwrap();
    let ic = "v1=0,v2=0,v3=0,v4=0,v5=0,v6=0,v7=0,v8=0,v9=0,v10=0,v11=11";
    let r = run_in(
        dir.path(),
        &[
            "tran",
            s(&paper("sec5.cir")),
            "--ic",
            ic,
            "-o",
            "out.csv",
            "--json",
        ],
    );
    r.ok();
    let v = r.json();
    approx::assert_relative_eq!(v["charge_initial"].as_f64().unwrap(), 11.0);
    let c = clusters(&v);
    assert_eq!(c.len(), 1, "{c:?}");
    approx::assert_abs_diff_eq!(c[0].1, 1.0, epsilon = 1e-6);
    let csv = Csv::read(&dir.path().join("out.csv"));
    let mut want = [0.0; 11];
    want[10] = 11.0;
    assert_eq!(csv.rows[0][1..], want);

    // A partial override keeps the other .ic values; V(node)= is accepted.
    let p = run(&[
        "-q",
        "tran",
        "netlists/paper/sec5.cir",
        "--tstop",
        "1",
        "--ic",
        "v1=0,V(v2)=1k",
    ]);
    p.ok();
    let mut want = SEC5_IC;
    want[0] = 0.0;
    want[1] = 1000.0;
    assert_eq!(Csv::parse(&p.stdout).rows[0][1..], want);

    run(&["tran", "netlists/paper/sec5.cir", "--ic", "zz=1"]).code(2);
    run(&["tran", "netlists/paper/sec5.cir", "--ic", "v1=abc"]).code(1);
    run(&["tran", "netlists/paper/sec5.cir", "--ic", "v1"]).code(1);
}

#[test]
fn steady_stops_early() {
    let dir = tempfile::tempdir().unwrap();
    let r = run_in(
        dir.path(),
        &[
            "-q",
            "tran",
            s(&paper("sec5.cir")),
            "--steady",
            "1e-9",
            "-o",
            "out.csv",
            "--json",
        ],
    );
    r.ok();
    let v = r.json();
    let tf = v["final_time"].as_f64().unwrap();
    assert!(tf < 40.0, "final_time {tf}");
    assert!(tf > 1.0, "final_time {tf}");
    assert_eq!(v["stop"]["kind"], "steady-state");
    approx::assert_relative_eq!(v["stop"]["time"].as_f64().unwrap(), tf);
    assert_eq!(v["steady_state"], true);
    assert!(v["final_rate"].as_f64().unwrap() < 1e-9);
    let csv = Csv::read(&dir.path().join("out.csv"));
    let last = csv.rows.last().unwrap();
    approx::assert_relative_eq!(last[0], tf, max_relative = 1e-12);
    for y in &last[1..] {
        approx::assert_abs_diff_eq!(*y, 2.0, epsilon = 1e-6);
    }
    run(&["tran", "netlists/paper/sec5.cir", "--steady", "0"]).code(1);
}

#[test]
fn example1_agreement_and_deadzone_clusters() {
    let dir = tempfile::tempdir().unwrap();
    let one = run_in(
        dir.path(),
        &["tran", s(&paper("example1.cir")), "-o", "a.csv", "--json"],
    );
    one.ok();
    let j = one.json();
    let c = clusters(&j);
    assert_eq!(c.len(), 1, "{c:?}");
    assert_eq!(j["agreement"], true);
    // Σ y(0) = 3 + 1 - 3 - 1 + 0 - 2 = -2 over six 1 F nodes.
    approx::assert_abs_diff_eq!(c[0].1, -2.0 / 6.0, epsilon = 1e-6);

    let two = run_in(
        dir.path(),
        &[
            "tran",
            s(&paper("example1-deadzone.cir")),
            "-o",
            "b.csv",
            "--json",
        ],
    );
    two.ok();
    let j = two.json();
    assert_eq!(j["agreement"], false);
    let c = clusters(&j);
    let names: Vec<Vec<String>> = c.iter().map(|x| x.0.clone()).collect();
    assert_eq!(
        names,
        [
            vec!["v1".to_string(), "v6".into()],
            vec!["v2".to_string(), "v3".into(), "v4".into(), "v5".into()],
        ]
    );
    // Charge is conserved, and the clusters are held apart by e1's dead
    // zone (d = 1): their gap is at most 1.
    approx::assert_abs_diff_eq!(2.0 * c[0].1 + 4.0 * c[1].1, -2.0, epsilon = 1e-6);
    let gap = (c[0].1 - c[1].1).abs();
    assert!(gap > 1e-3 && gap <= 1.0 + 1e-6, "gap {gap}");
    let csv = Csv::read(&dir.path().join("b.csv"));
    assert_eq!(csv.rows[0][1..], [3.0, 1.0, -3.0, -1.0, 0.0, -2.0]);
}

/// tests/fixtures/negative-edge.cir: y_a = e^t, y_b = −e^t; |y| passes the
/// divergence bound 1e9 at t = ln(1e9) ≈ 20.72.
fn diverge(extra: &[&str]) -> (Run, Csv, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let f = fixture("negative-edge.cir");
    let mut args = vec!["tran", s(&f), "-o", "out.csv"];
    args.extend_from_slice(extra);
    let r = run_in(dir.path(), &args);
    r.code(4);
    r.stderr_has("diverged");
    let csv = Csv::read(&dir.path().join("out.csv"));
    assert_eq!(listing(dir.path()), ["out.csv"]);
    (r, csv, dir)
}

#[test]
fn negative_edge_diverges_with_exit_4_and_partial_csv() {
    for extra in [&[][..], &["--reltol", "1e-6"][..]] {
        let (_, csv, _d) = diverge(extra);
        assert_eq!(csv.header, ["time", "V(a)", "V(b)"]);
        assert_eq!(csv.rows[0], [0.0, 1.0, -1.0]);
        // The output grid (0.1 s) up to the divergence, then the last step.
        assert!(csv.rows.len() > 150, "{} rows", csv.rows.len());
        let (last, earlier) = csv.rows.split_last().unwrap();
        for w in csv.rows.windows(2) {
            assert!(w[1][0] > w[0][0]);
        }
        for r in earlier {
            assert!(r[1].abs() <= 1e9 && r[2].abs() <= 1e9, "{r:?}");
            // Σ y = 0 is conserved.
            assert!((r[1] + r[2]).abs() <= 1e-9 * r[1].abs(), "{r:?}");
        }
        assert!(last[1].abs() > 1e9, "{last:?}");
        assert!(last[0] < 40.0);
    }
    // With tight tolerances the solution is e^t and the time is ln(1e9).
    let (_, csv, _d) = diverge(&["--reltol", "1e-6"]);
    let t_last = csv.rows.last().unwrap()[0];
    assert!(
        (t_last - 1e9f64.ln()).abs() < 0.1,
        "diverged at t = {t_last}"
    );
    for r in &csv.rows {
        assert!(rel(r[1], r[0].exp(), 0.0) < 0.01, "{r:?} vs e^t");
    }
    // The JSON summary (stdout with -o) says so too.
    let (r, _, _d) = diverge(&["--reltol", "1e-6", "--json"]);
    let v = r.json();
    assert_eq!(v["stop"]["kind"], "diverged");
    approx::assert_relative_eq!(v["stop"]["time"].as_f64().unwrap(), t_last);
}

/// At the default tolerances the divergence is reported at the right time:
/// ζ = 2e^t crosses the bound 1e9 at ln(1e9) = 20.72; 0.1 s is 0.5 % of it
/// (the run says 20.70).
#[test]
fn negative_edge_diverges_near_ln_1e9_by_default() {
    let (r, csv, _d) = diverge(&["--json"]);
    let t_last = csv.rows.last().unwrap()[0];
    assert!(
        (t_last - 1e9f64.ln()).abs() < 0.1,
        "diverged at t = {t_last}"
    );
    let v = r.json();
    assert_eq!(v["stop"]["kind"], "diverged");
    approx::assert_relative_eq!(v["stop"]["time"].as_f64().unwrap(), t_last);
}

/// At the default tolerances (reltol 1e-3, trtol 7) the steps are capped by
/// tmax = 0.1 s. BDF2 (`method=gear`, error constant 2/9) got y_a(20) 6.4 %
/// high (5.16e8 against e^20 = 4.85e8; ngspice's trapezoidal rule: 4.93e8,
/// 1.6 %); TR-BDF2 (0.040) stays within 5 % of e^t on every row.
#[test]
fn negative_edge_follows_e_t_within_5_percent_by_default() {
    let (_, csv, _d) = diverge(&[]);
    for r in &csv.rows {
        assert!(rel(r[1], r[0].exp(), 0.0) < 0.05, "{r:?} vs e^t");
    }
}

#[test]
fn tran_usage_and_input_errors() {
    let sec5 = "netlists/paper/sec5.cir";
    run(&["tran", sec5, "--tstop", "0"]).code(1);
    run(&["tran", sec5, "--tstep", "0"]).code(1);
    run(&["tran", sec5, "--tstop", "1", "--tstep", "1e-9"]).code(1);
    // No .tran card and no --tstop.
    let e = run(&["tran", "netlists/paper/cocontent.cir"]);
    e.code(2);
    e.stderr_has("no .tran card");
}

/// The RC step of docs/benchmarks.md §4 (1 Ω, 1 F, `.tran 0.1 10`, no
/// `.options`) against its exponential 1 − e^(−t): TR-BDF2 (the default)
/// is measured at 1.35e-4, below ngspice's 2.52e-4 (trapezoidal, same
/// deck); the bound 2.0e-4 leaves room for rounding but not for BDF2, which
/// `.options method=gear` still selects and which is measured at 1.13e-3
/// (asserted above 5e-4). `method=trap` is not implemented: a warning that
/// says so, and TR-BDF2 is used; an unknown method is an error.
#[test]
fn rc_step_beats_ngspice_with_trbdf2_and_gear_stays_selectable() {
    let dir = tempfile::tempdir().unwrap();
    let deck = |extra: &str| {
        format!("RC step\nV1 in 0 1\nR1 in a 1\nC1 a 0 1\n.ic V(a)=0\n.tran 0.1 10\n{extra}.end\n")
    };
    let worst = |name: &str, extra: &str| -> (f64, Run) {
        std::fs::write(dir.path().join(name), deck(extra)).unwrap();
        let r = run_in(dir.path(), &["tran", name, "-o", "out.csv"]);
        r.ok();
        let csv = Csv::read(&dir.path().join("out.csv"));
        let a = csv.col("V(a)");
        let e = csv
            .rows
            .iter()
            .map(|r| (r[a] - (1.0 - (-r[0]).exp())).abs())
            .fold(0.0, f64::max);
        assert_eq!(csv.rows.len(), 101);
        (e, r)
    };
    let (e, _) = worst("rc.cir", "");
    assert!(e < 2.0e-4, "TR-BDF2: {e:e}");
    let (e_gear, _) = worst("gear.cir", ".options method=gear\n");
    assert!(e_gear > 5e-4, "gear: {e_gear:e}");
    let (e_trap, r) = worst("trap.cir", ".options method=trap\n");
    r.stderr_has("method=trap is not implemented");
    assert_eq!(e_trap, e);
    std::fs::write(dir.path().join("bad.cir"), deck(".options method=euler\n")).unwrap();
    run_in(dir.path(), &["tran", "bad.cir"])
        .code(2)
        .stderr_has("unknown integration method `euler`");
}
