//! End-to-end tests of `sncircuit dc sweep` (the paper's Algorithm 1),
//! `--emit-model` and `sncircuit dc NETLIST` (`.dc` cards).

mod common;

use common::oracle::*;
use common::*;

/// The default sweep: no netlist, so the bundled section V network.
#[test]
fn bundled_sweep_matches_the_series_closed_form() {
    let r = run_in(
        &std::env::temp_dir(),
        &["dc", "sweep", "v1", "v4", "-100", "100"],
    );
    r.ok();
    r.stderr_has("note: no netlist given");
    r.stderr_has("bundled section V network");
    let csv = Csv::parse(&r.stdout);
    assert_eq!(csv.header, ["zeta", "mu"]);
    assert_eq!(csv.rows.len(), 201);
    for (k, row) in csv.rows.iter().enumerate() {
        let (zeta, mu) = (row[0], row[1]);
        approx::assert_relative_eq!(zeta, -100.0 + k as f64, max_relative = 1e-12);
        let want = series_mu(zeta, &SEC5_PATH);
        if zeta == 0.0 {
            assert!(mu.abs() < 1e-12, "mu(0) = {mu}");
        } else {
            assert!(
                rel(mu, want, 0.0) < 1e-6,
                "zeta = {zeta}: mu = {mu}, closed form {want}"
            );
        }
    }
    // Same thing with the bundled file given explicitly.
    let r2 = run(&[
        "dc",
        "sweep",
        "v1",
        "v4",
        "-100",
        "100",
        "netlists/paper/sec5.cir",
    ]);
    r2.ok();
    assert!(!r2.stderr.contains("no netlist given"), "{}", r2.stderr);
    let csv2 = Csv::parse(&r2.stdout);
    for (a, b) in csv.rows.iter().zip(&csv2.rows) {
        assert_eq!(a[0], b[0]);
        assert!(rel(a[1], b[1], 1e-12) < 1e-9, "{a:?} vs {b:?}");
    }
}

#[test]
fn negative_bounds_parse_as_numbers() {
    let r = run(&["dc", "sweep", "v1", "v4", "-1e-3", "1e-3"]);
    r.ok();
    let csv = Csv::parse(&r.stdout);
    assert_eq!(csv.rows.len(), 201);
    assert_eq!(csv.rows[0][0], -1e-3);
    assert_eq!(csv.rows[200][0], 1e-3);
    assert_eq!(csv.rows[100][0], 0.0);
    for row in &csv.rows {
        if row[0] != 0.0 {
            let want = series_mu(row[0], &SEC5_PATH);
            assert!(rel(row[1], want, 0.0) < 1e-6, "{row:?} vs {want}");
        }
    }
    // Both bounds negative, and other spellings of numbers.
    let r = run(&["dc", "sweep", "v1", "v4", "-2e0", "-.5", "--points", "4"]);
    r.ok();
    let z = Csv::parse(&r.stdout).column("zeta");
    assert_eq!(z, [-2.0, -1.5, -1.0, -0.5]);
}

/// The last sample of `--points N` is STOP itself.
#[test]
fn points_grid_ends_exactly_at_stop() {
    let r = run(&["dc", "sweep", "v1", "v4", "-1e-3", "-1e-4", "--points", "3"]);
    r.ok();
    let z = Csv::parse(&r.stdout).column("zeta");
    assert_eq!(z, [-1e-3, -5.5e-4, -1e-4]);
}

#[test]
fn points_and_step() {
    let r = run(&["dc", "sweep", "v1", "v4", "-2", "2", "--points", "11"]);
    r.ok();
    let z = Csv::parse(&r.stdout).column("zeta");
    assert_eq!(z.len(), 11);
    for (k, v) in z.iter().enumerate() {
        approx::assert_abs_diff_eq!(*v, -2.0 + 0.4 * k as f64, epsilon = 1e-12);
    }

    let r = run(&["dc", "sweep", "v1", "v4", "-2", "2", "--step", "0.5"]);
    r.ok();
    let z = Csv::parse(&r.stdout).column("zeta");
    assert_eq!(z, [-2.0, -1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0]);

    // A step that does not divide the range: STOP is still the last point.
    let r = run(&["dc", "sweep", "v1", "v4", "-1", "1", "--step", "0.3"]);
    r.ok();
    let z = Csv::parse(&r.stdout).column("zeta");
    assert_eq!(*z.first().unwrap(), -1.0);
    assert_eq!(*z.last().unwrap(), 1.0);
    assert!(z
        .windows(2)
        .all(|w| w[1] > w[0] && w[1] - w[0] <= 0.3 + 1e-12));

    // Descending sweeps go from START to STOP.
    let r = run(&["dc", "sweep", "v1", "v4", "1", "-1", "--points", "3"]);
    r.ok();
    let c = Csv::parse(&r.stdout);
    assert_eq!(c.column("zeta"), [1.0, 0.0, -1.0]);
    let mu = c.column("mu");
    approx::assert_relative_eq!(mu[0], -mu[2], max_relative = 1e-9);

    run(&[
        "dc", "sweep", "v1", "v4", "-1", "1", "--points", "3", "--step", "1",
    ])
    .code(1);
    run(&["dc", "sweep", "v1", "v4", "-1", "1", "--points", "0"]).code(1);
    run(&["dc", "sweep", "v1", "v4", "-1", "1", "--step", "0"]).code(1);
    run(&["dc", "sweep", "v1", "v4", "-1", "1", "--step", "-0.5"]).code(1);
    run(&["dc", "sweep", "v1", "v4", "-1", "x"]).code(1);
}

/// tests/fixtures/bridge.cir: p=0, a=1, b=2, q=3.
const BRIDGE: [(usize, usize, f64); 5] = [
    (0, 1, 1.0),
    (0, 2, 0.5),
    (1, 3, 0.5),
    (2, 3, 1.0),
    (1, 2, 1.0),
];

#[test]
fn without_removes_an_edge() {
    let f = fixture("bridge.cir");
    // By hand: 5/7 S with the bridge edge, (1+2)||(2+1) = 1.5 Ω without it.
    let g_full = 1.0 / effective_resistance(4, &BRIDGE, 0, 3);
    let g_cut = 1.0 / effective_resistance(4, &BRIDGE[..4], 0, 3);
    approx::assert_relative_eq!(g_full, 5.0 / 7.0, max_relative = 1e-12);
    approx::assert_relative_eq!(g_cut, 2.0 / 3.0, max_relative = 1e-12);

    let full = run(&["dc", "sweep", "p", "q", "-2", "2", "--points", "5", s(&f)]);
    full.ok();
    let cut = run(&[
        "dc",
        "sweep",
        "p",
        "q",
        "-2",
        "2",
        "--points",
        "5",
        s(&f),
        "--without",
        "r5",
    ]);
    cut.ok();
    for (text, g) in [(&full.stdout, g_full), (&cut.stdout, g_cut)] {
        let c = Csv::parse(text);
        assert_eq!(c.rows.len(), 5);
        for row in &c.rows {
            approx::assert_abs_diff_eq!(row[1], g * row[0], epsilon = 1e-9);
        }
    }
    // Names are case-insensitive and the option repeats: without r2 and r5
    // only p-a-q is left (1 + 2 Ω in series).
    let two = run(&[
        "dc",
        "sweep",
        "p",
        "q",
        "-2",
        "2",
        "--points",
        "5",
        s(&f),
        "--without",
        "R2",
        "--without",
        "r5",
    ]);
    two.ok();
    for row in Csv::parse(&two.stdout).rows {
        approx::assert_abs_diff_eq!(row[1], row[0] / 3.0, epsilon = 1e-9);
    }
    let bad = run(&["dc", "sweep", "p", "q", "-1", "1", s(&f), "--without", "r9"]);
    bad.code(2);
    bad.stderr_has("r9");
}

#[test]
fn nodes_adds_potential_columns() {
    let f = fixture("bridge.cir");
    let r = run(&[
        "dc",
        "sweep",
        "p",
        "q",
        "-1",
        "1",
        "--points",
        "3",
        s(&f),
        "--nodes",
        "a,B,q",
    ]);
    r.ok();
    let c = Csv::parse(&r.stdout);
    assert_eq!(c.header, ["zeta", "mu", "V(a)", "V(b)", "V(q)"]);
    for row in &c.rows {
        let (z, va, vb, vq) = (row[0], row[2], row[3], row[4]);
        approx::assert_abs_diff_eq!(va - vq, 4.0 / 7.0 * z, epsilon = 1e-9);
        approx::assert_abs_diff_eq!(vb - vq, 3.0 / 7.0 * z, epsilon = 1e-9);
    }
    // On the bundled network: V(v2) - V(v4) is ζ minus the tension of e1.
    let r = run(&[
        "dc",
        "sweep",
        "v1",
        "v4",
        "-1",
        "1",
        "--points",
        "5",
        "--nodes",
        "v2,v4,v11",
    ]);
    r.ok();
    let c = Csv::parse(&r.stdout);
    assert_eq!(c.header, ["zeta", "mu", "V(v2)", "V(v4)", "V(v11)"]);
    for row in &c.rows {
        let (z, mu) = (row[0], row[1]);
        let e1 = mu.signum() * (mu.abs() / 3.0).powf(1.0 / 0.4);
        approx::assert_abs_diff_eq!(row[2] - row[3], z - e1, epsilon = 1e-6);
        // v11 hangs off v4 alone: no current, same potential.
        approx::assert_abs_diff_eq!(row[4], row[3], epsilon = 1e-9);
    }
    run(&["dc", "sweep", "v1", "v4", "-1", "1", "--nodes", "zz"]).code(2);
    run(&["dc", "sweep", "v1", "zz", "-1", "1"]).code(2);
    run(&["dc", "sweep", "v1", "v1", "-1", "1"]).code(2);
}

#[test]
fn netlist_option_and_positional_agree() {
    let f = fixture("bridge.cir");
    let a = run(&["dc", "sweep", "p", "q", "-1", "1", "--points", "7", s(&f)]);
    let b = run(&[
        "dc",
        "sweep",
        "p",
        "q",
        "-1",
        "1",
        "--points",
        "7",
        "--netlist",
        s(&f),
    ]);
    a.ok();
    b.ok();
    assert_eq!(a.stdout, b.stdout);
    assert!(!b.stderr.contains("bundled"), "{}", b.stderr);
    // Not both.
    run(&[
        "dc",
        "sweep",
        "p",
        "q",
        "-1",
        "1",
        s(&f),
        "--netlist",
        s(&f),
    ])
    .code(1);
}

#[test]
fn output_file_and_stdout_dash() {
    let dir = tempfile::tempdir().unwrap();
    let r = run_in(
        dir.path(),
        &[
            "dc", "sweep", "v1", "v4", "-5", "5", "--points", "11", "-o", "fe.csv",
        ],
    );
    r.ok();
    assert!(r.stdout.is_empty(), "{}", r.stdout);
    let file = std::fs::read_to_string(dir.path().join("fe.csv")).unwrap();
    let dash = run(&[
        "dc", "sweep", "v1", "v4", "-5", "5", "--points", "11", "-o", "-",
    ]);
    dash.ok();
    assert_eq!(file, dash.stdout);
    assert_eq!(listing(dir.path()), ["fe.csv"]);
}

/// Linear interpolation in a sorted table.
fn interpolate(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    let k = xs.windows(2).position(|w| w[0] <= x && x <= w[1]).unwrap();
    let t = (x - xs[k]) / (xs[k + 1] - xs[k]);
    ys[k] + t * (ys[k + 1] - ys[k])
}

/// The `(ζ,μ)` pairs of a `.model NAME pwl` card as written by --emit-model.
fn model_points(card: &str, name: &str) -> Vec<(f64, f64)> {
    let mut lines = card.lines();
    assert!(
        lines
            .next()
            .unwrap()
            .starts_with("* equivalent edge function between"),
        "{card}"
    );
    assert_eq!(lines.next().unwrap(), format!(".model {name} pwl"));
    let mut pts = Vec::new();
    for l in lines {
        let rest = l.strip_prefix('+').unwrap_or_else(|| panic!("line {l:?}"));
        let pairs: Vec<&str> = rest.split_whitespace().collect();
        assert!((1..=4).contains(&pairs.len()), "{l:?}");
        for p in pairs {
            let inner = p.strip_prefix('(').unwrap().strip_suffix(')').unwrap();
            let (z, m) = inner.split_once(',').unwrap();
            pts.push((z.parse().unwrap(), m.parse().unwrap()));
        }
    }
    pts
}

#[test]
fn emit_model_writes_a_reusable_pwl_card() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let r = run_in(
        d,
        &[
            "dc",
            "sweep",
            "v1",
            "v4",
            "-10",
            "10",
            "--points",
            "81",
            "-o",
            "fe.csv",
            "--emit-model",
            "fe",
        ],
    );
    r.ok();
    r.stderr_has("fe.model");
    assert_eq!(listing(d), ["fe.csv", "fe.model"]);
    let csv = Csv::read(&d.join("fe.csv"));
    let card = std::fs::read_to_string(d.join("fe.model")).unwrap();
    let pts = model_points(&card, "fe");
    assert_eq!(pts.len(), 81);
    for (p, row) in pts.iter().zip(&csv.rows) {
        assert_eq!(p.0, row[0]);
        assert_eq!(p.1, row[1]);
    }

    // Reuse: a source of ζ volts across one `fe` edge, included relative to
    // the including netlist (op runs from another directory). At a sample
    // (5) and between samples (5.1): the flow is the table's interpolation,
    // which is within interpolation error of the exact μ̄(ζ) — the chord of
    // a concave curve over [5, 5.25] lies below it by at most ~1e-4 here.
    let zs = csv.column("zeta");
    let ms = csv.column("mu");
    for (k, zeta) in [5.0, 5.1].into_iter().enumerate() {
        let net = d.join(format!("use{k}.cir"));
        std::fs::write(
            &net,
            format!(
                "Reuse the equivalent edge function\n.include \"fe.model\"\nR1 a b fe\nV1 a b {zeta}\n.op\n.end\n"
            ),
        )
        .unwrap();
        let op = run(&["op", "--json", s(&net)]);
        op.ok();
        let v = op.json();
        let flow = v["edges"][0]["flow"].as_f64().unwrap();
        let interp = interpolate(&zs, &ms, zeta);
        approx::assert_relative_eq!(flow, interp, max_relative = 1e-9);
        let exact = series_mu(zeta, &SEC5_PATH);
        // (The samples themselves are within 1e-6 of the exact values.)
        assert!(
            flow <= exact * (1.0 + 1e-6),
            "chord above a concave curve: {flow} > {exact}"
        );
        let tol = if zeta == 5.0 { 1e-6 } else { 1e-3 };
        assert!(rel(flow, exact, 0.0) < tol, "{flow} vs {exact}");
        approx::assert_relative_eq!(
            v["voltage_sources"][0][1].as_f64().unwrap(),
            flow,
            max_relative = 1e-9
        );
    }

    // The sweep CSV itself is a valid `pwl file=` table, with the same edge.
    std::fs::write(
        d.join("use-csv.cir"),
        "The sweep CSV as a table\n.model fe pwl file=\"fe.csv\"\nR1 a b fe\nV1 a b 5.1\n.end\n",
    )
    .unwrap();
    std::fs::write(
        d.join("use-card.cir"),
        "The emitted card\n.include fe.model\nR1 a b fe\nV1 a b 5.1\n.end\n",
    )
    .unwrap();
    let from_csv = run(&["op", "--json", s(&d.join("use-csv.cir"))]).json();
    let from_card = run(&["op", "--json", s(&d.join("use-card.cir"))]).json();
    assert_eq!(from_csv["edges"][0]["flow"], from_card["edges"][0]["flow"]);

    // --model-file puts the card elsewhere, and NAME.model is not written.
    std::fs::create_dir(d.join("lib")).unwrap();
    run_in(
        d,
        &[
            "dc",
            "sweep",
            "v1",
            "v4",
            "-2",
            "2",
            "--points",
            "9",
            "--emit-model",
            "fe2",
            "--model-file",
            "lib/fe2.inc",
        ],
    )
    .ok();
    assert!(!d.join("fe2.model").exists());
    let card = std::fs::read_to_string(d.join("lib").join("fe2.inc")).unwrap();
    let pts = model_points(&card, "fe2");
    assert_eq!(pts.len(), 9);
    assert_eq!(pts[0].0, -2.0);
    assert_eq!(pts[8].0, 2.0);
    // --model-file needs --emit-model.
    run_in(
        d,
        &["dc", "sweep", "v1", "v4", "-2", "2", "--model-file", "x"],
    )
    .code(1);
    assert!(temp_files(d).is_empty());
}

#[test]
fn folding_sweep_lists_branches() {
    let f = fixture("tunnel-fold.cir");
    let r = run(&["dc", "sweep", "p", "q", "0", "2", s(&f), "--points", "101"]);
    r.ok();
    r.stderr_has("folds");
    let c = Csv::parse(&r.stdout);
    assert_eq!(c.header, ["zeta", "mu", "branch"]);
    let branches: std::collections::BTreeSet<i64> =
        c.column("branch").iter().map(|b| *b as i64).collect();
    assert!(branches.len() >= 3, "{branches:?}");
    // The flow is continuous along the traced curve, and ζ turns back.
    let z = c.column("zeta");
    assert!(z.windows(2).any(|w| w[1] < w[0]), "no turning point");
}

#[test]
fn dot_dc_card() {
    let f = fixture("net-with-dot-dc.cir");
    let r = run(&["dc", s(&f)]);
    r.ok();
    let c = Csv::parse(&r.stdout);
    assert_eq!(c.header, ["v1", "V(a)", "V(b)", "I(v1)"]);
    assert_eq!(c.column("v1"), [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
    for row in &c.rows {
        approx::assert_abs_diff_eq!(row[1], row[0], epsilon = 1e-12);
        approx::assert_abs_diff_eq!(row[2], row[0] / 2.0, epsilon = 1e-12);
        approx::assert_abs_diff_eq!(row[3], -row[0] / 2000.0, epsilon = 1e-15);
    }
    let dir = tempfile::tempdir().unwrap();
    run_in(dir.path(), &["dc", s(&f), "-o", "sweep.csv"]).ok();
    assert_eq!(
        std::fs::read_to_string(dir.path().join("sweep.csv")).unwrap(),
        r.stdout
    );
    // A netlist without a .dc card is an input error.
    let e = run(&["dc", "netlists/paper/sec5.cir"]);
    e.code(2);
    e.stderr_has("no .dc card");
}

/// `--json` prints the sweep summary as JSON instead of text: on stderr
/// when the CSV goes to stdout, on stdout when `-o` names a file. (At commit
/// 5c59e27 stderr held the text summary and the floating-component note
/// followed by the JSON, even with `-q`, so it did not parse.)
#[test]
fn sweep_json_summary() {
    let r = run(&[
        "-q",
        "dc",
        "sweep",
        "v1",
        "v4",
        "-1",
        "1",
        "--points",
        "3",
        "--json",
        "netlists/paper/sec5.cir",
    ]);
    r.ok();
    assert_eq!(Csv::parse(&r.stdout).rows.len(), 3);
    let v: serde_json::Value = serde_json::from_str(&r.stderr)
        .unwrap_or_else(|e| panic!("stderr is not JSON ({e}):\n{}", r.stderr));
    assert_eq!(v["points"], 3);
    assert!(v["folds"].as_array().unwrap().is_empty());
    assert!(v["max_residual"].as_f64().unwrap() < 1e-6);

    let dir = tempfile::tempdir().unwrap();
    let f = run_in(
        dir.path(),
        &[
            "dc",
            "sweep",
            "v1",
            "v4",
            "-1",
            "1",
            "--points",
            "3",
            "--json",
            "-o",
            "fe.csv",
            s(&paper("sec5.cir")),
        ],
    );
    f.ok();
    assert_eq!(f.json()["points"], 3);
    assert_eq!(Csv::read(&dir.path().join("fe.csv")).rows.len(), 3);
}

/// `sncircuit gen random` with power-law edges (the benchmark networks of
/// `bench/run.py`), written to `net.cir` in `dir`.
fn gen_power_network(dir: &std::path::Path, nodes: usize) {
    let n = nodes.to_string();
    run_in(
        dir,
        &[
            "gen",
            "random",
            "--nodes",
            &n,
            "--avg-degree",
            "3",
            "--seed",
            "1",
            "--sources",
            "2",
            "--families",
            "power",
            "-o",
            "net.cir",
        ],
    )
    .ok();
}

/// The sweep target of issue 3 (≤ 3 numeric factorisations per point on
/// average) on a 2 000-node power-law network, with its accuracy. A point
/// whose predictor is within tolerance converges after one Newton step, and
/// the edges the device-current test leaves unsettled (chains whose tension
/// crosses zero between points) are settled by local relaxation instead of
/// more factorisations: 1.48 per point when written (2.28 before either).
/// Factorisation counts are deterministic, so this is no timing test. The
/// error bound 10⁻⁶·max|μ| (measured 3.7·10⁻⁹, reltol 10⁻³) is what a
/// converged point must meet; an accepted point whose branch equations are
/// off within vntol, the hole an early version of the relaxation had, gave
/// 6·10⁻⁴ on the 10⁵-node network.
#[test]
fn random_sweep_takes_at_most_3_factorizations_per_point_and_stays_accurate() {
    let dir = tempfile::tempdir().unwrap();
    gen_power_network(dir.path(), 2000);
    let sweep = |out: &str, extra: &[&str]| {
        let mut args = vec![
            "dc", "sweep", "n1", "n1000", "-10", "10", "--points", "201", "--json", "-o", out,
            "net.cir",
        ];
        args.extend_from_slice(extra);
        let r = run_in(dir.path(), &args);
        r.ok();
        (r.json(), Csv::read(&dir.path().join(out)).column("mu"))
    };
    let (js, mu) = sweep("sw.csv", &[]);
    let (_, reference) = sweep(
        "ref.csv",
        &["--reltol", "1e-10", "--vntol", "1e-13", "--abstol", "1e-15"],
    );
    let f = js["factorizations_per_point"].as_f64().unwrap();
    assert!(
        f <= 3.0,
        "{f} factorisations per sweep point (measured 1.48)"
    );
    let scale = reference.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    let err = mu
        .iter()
        .zip(&reference)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f64, f64::max)
        / scale;
    assert!(
        err <= 1e-6,
        "sweep error {err:e} of max|μ| (measured 3.7e-9)"
    );
}

/// Regression guard for the large-sweep slowdown fixed on 2026-12-15. On
/// this 3·10⁴-node power-law network some edges settle at 10⁻¹¹–10⁻¹⁴ V
/// while they carry 10⁻⁴ A. With the slope cap at 10⁻³·vntol, and a
/// device-current test that ignored the rounding of such tensions, some
/// points took 38–56 Newton iterations: 9.0 per point over 41 points. The
/// fixed engine took 6.1, and 3.9 since the device-current test compares
/// with the linearisation and unsettled edges are relaxed locally. The bound
/// 7 leaves room for harmless changes and catches the regression. Iteration counts are deterministic, so this is no
/// timing test. It is ignored only because a debug build takes minutes: run
/// it with `cargo test --release --test dc_sweep -- --ignored`.
#[test]
#[ignore = "slow in debug builds (3·10⁴ nodes); run with --release -- --ignored"]
fn large_random_sweep_needs_few_newton_iterations_per_point() {
    let dir = tempfile::tempdir().unwrap();
    gen_power_network(dir.path(), 30000);
    let r = run_in(
        dir.path(),
        &[
            "dc", "sweep", "n1", "n15000", "-10", "10", "--points", "41", "--json", "-o", "sw.csv",
            "net.cir",
        ],
    );
    r.ok();
    let it = r.json()["iterations_per_point"].as_f64().unwrap();
    assert!(
        it <= 7.0,
        "{it} Newton iterations per sweep point (fixed engine: 6.1)"
    );
}
