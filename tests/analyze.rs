//! `sncircuit analyze` end to end: the text report (insta snapshots), the
//! JSON schema of docs/commands.md, `--simulate` against the paper's
//! section V numbers, `-o`, and the exit codes.

mod common;
use common::*;

/// The text report with the analysis defaults (no simulation): every number
/// in it comes from closed forms or from the Algorithm 1 sweep at the deck's
/// tolerances, so it is deterministic.
fn report(args: &[&str]) -> String {
    let mut a = vec!["analyze"];
    a.extend_from_slice(args);
    let r = run(&a);
    r.ok();
    r.stdout.clone()
}

#[test]
fn snapshot_sec5_f1_agreement() {
    insta::assert_snapshot!(report(&["netlists/paper/sec5-f1.cir"]));
}

#[test]
fn snapshot_sec5_f2_not_guaranteed() {
    insta::assert_snapshot!(report(&["netlists/paper/sec5-f2.cir"]));
}

#[test]
fn snapshot_sec5_f3_convergence() {
    insta::assert_snapshot!(report(&["netlists/paper/sec5-f3.cir"]));
}

#[test]
fn snapshot_example1_deadzone_pair_erratum() {
    insta::assert_snapshot!(report(&[
        "netlists/paper/example1-deadzone.cir",
        "--pair",
        "v2,v1"
    ]));
}

#[test]
fn snapshot_cocontent_no_verdict() {
    insta::assert_snapshot!(report(&["netlists/paper/cocontent.cir"]));
}

#[test]
fn json_schema_fields() {
    let v = run(&["analyze", "--json", "netlists/paper/sec5-f3.cir"]).json();
    assert_eq!(v["verdict"], "convergence");
    assert_eq!(v["possible_cluster_counts"], serde_json::json!([1, 4]));
    assert!(v["predicted_agreement_value"].is_null());
    assert!(v["simulation"].is_null());
    assert_eq!(v["network"]["class"], "signed");
    assert_eq!(v["edges"].as_array().unwrap().len(), 14);
    let e = &v["edges"][13];
    assert_eq!(e["name"], "re14");
    assert_eq!(e["sign"], "strictly-negative");
    let a = &v["attackers"][0];
    assert_eq!(a["edge"], "re14");
    assert_eq!(a["single_cycle"], true);
    assert_eq!(a["corollary7_counts"], serde_json::json!([1, 4]));
    assert_eq!(a["zero_set"][0]["kind"], "interval");
    // The 401-point grid has step 0.5: the zero set ends at the samples ±9.
    assert_eq!(a["zero_set"][0]["lo"], -9.0);
    assert_eq!(a["zero_set"][0]["hi"], 9.0);
    assert_eq!(a["samples"].as_array().unwrap().len(), 401);
    let v = run(&["analyze", "--json", "netlists/paper/sec5-f1.cir"]).json();
    assert_eq!(v["verdict"], "agreement");
    assert_eq!(v["predicted_agreement_value"], 2.0);
    let v = run(&["analyze", "--json", "netlists/paper/sec5-f2.cir"]).json();
    assert_eq!(v["verdict"], "not-guaranteed");
    assert!(v["witness_zeta"].as_f64().is_some());
    let v = run(&["analyze", "--json", "netlists/paper/cocontent.cir"]).json();
    assert_eq!(v["verdict"], "no-verdict");
    assert!(v["failed_hypothesis"].as_str().unwrap().contains("ve3"));
}

/// Section V with F3, simulated to steady state: the paper reports four
/// clusters, the maximum {v1, v5, v6, v7} near 6.55, the minimum {v4, v11}
/// near −2.45, 9 apart. Tolerances: the paper's two decimals (±0.05) for the
/// values, and 1e-4 for the final tension (the run stops at |dy/dt| < 1e-9
/// V/s, with a decay time of about 10 s left: ~1e-8 V from the limit).
#[test]
fn simulate_f3_reproduces_section_v() {
    let v = run(&[
        "analyze",
        "--json",
        "--simulate",
        "netlists/paper/sec5-f3.cir",
    ])
    .json();
    let sim = &v["simulation"];
    assert_eq!(sim["outcome"], "steady-state");
    assert_eq!(sim["consistent"], true);
    let cl = sim["clusters"].as_array().unwrap();
    assert_eq!(cl.len(), 4);
    assert_eq!(cl[0]["nodes"], serde_json::json!(["v1", "v5", "v6", "v7"]));
    assert_eq!(cl[3]["nodes"], serde_json::json!(["v4", "v11"]));
    let (top, bot) = (
        cl[0]["value"].as_f64().unwrap(),
        cl[3]["value"].as_f64().unwrap(),
    );
    assert!(
        (top - 6.55).abs() < 0.05 && (bot + 2.45).abs() < 0.05,
        "{top} {bot}"
    );
    let z = sim["attacker_tensions"][0][1].as_f64().unwrap();
    assert!((z - 9.0).abs() < 1e-4, "{z}");
    assert!((top - bot - z).abs() < 1e-6);
    // Conservation: Σ y = 22 at the end too (4 + 1 + 4 + 2 nodes).
    let sum: f64 = cl
        .iter()
        .map(|c| c["value"].as_f64().unwrap() * c["nodes"].as_array().unwrap().len() as f64)
        .sum();
    assert!((sum - 22.0).abs() < 1e-6, "{sum}");
}

#[test]
fn simulate_f1_agrees_at_the_mean() {
    let r = run(&["analyze", "--simulate", "netlists/paper/sec5-f1.cir"]);
    r.ok();
    assert!(
        r.stdout
            .contains("agreement at 2.00000000 as predicted (2.00000000)"),
        "{}",
        r.stdout
    );
}

#[test]
fn simulate_f2_diverges_with_exit_4_and_writes_the_report() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("f2.txt");
    let r = run(&[
        "analyze",
        "--simulate",
        "netlists/paper/sec5-f2.cir",
        "-o",
        s(&out),
    ]);
    r.code(4).stderr_has("diverged at t =");
    assert!(r.stdout.is_empty());
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.contains("verdict: not-guaranteed"), "{text}");
    assert!(text.contains("observed: DIVERGED"), "{text}");
    assert!(text.contains("-> consistent"), "{text}");
    assert!(temp_files(dir.path()).is_empty());
}

#[test]
fn output_file_is_written_atomically_and_nothing_on_stdout() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.json");
    let r = run(&[
        "analyze",
        "--json",
        "netlists/paper/sec5.cir",
        "-o",
        s(&out),
    ]);
    r.ok();
    assert!(r.stdout.is_empty());
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(v["verdict"], "agreement");
    assert_eq!(listing(dir.path()), vec!["r.json".to_string()]);
}

#[test]
fn bad_arguments_have_documented_exit_codes() {
    run(&["analyze", "netlists/paper/sec5.cir", "--range", "-1"])
        .code(1)
        .stderr_has("--range");
    run(&["analyze", "netlists/paper/sec5.cir", "--range", "nan"]).code(1);
    run(&["analyze", "netlists/paper/sec5.cir", "--points", "2"]).code(1);
    run(&["analyze", "netlists/paper/sec5.cir", "--pair", "v1"])
        .code(1)
        .stderr_has("--pair v1,v2");
    run(&["analyze", "netlists/paper/sec5.cir", "--pair", "v1,zz"])
        .code(2)
        .stderr_has("no node named `zz`");
    run(&["analyze", "netlists/paper/sec5.cir", "--zero-tol", "0"]).code(1);
    run(&["analyze", "does-not-exist.cir"]).code(2);
    run(&["analyze"]).code(1);
}

/// `--plot` draws Theorem 2's criterion for the attacker (a PNG with its
/// signature and a plausible size), and refuses a network with no attacker
/// before writing anything.
#[test]
fn plot_draws_the_criterion_or_refuses() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("f1.png");
    run(&["analyze", "netlists/paper/sec5-f1.cir", "--plot", s(&png)]).ok();
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert!(bytes.len() > 10_000, "{} bytes", bytes.len());
    let svg = dir.path().join("none.svg");
    run(&["analyze", "netlists/paper/cocontent.cir", "--plot", s(&svg)])
        .code(2)
        .stderr_has("no non-strictly-positive edge");
    assert!(!svg.exists());
}
