//! Output snapshots taken before the solver's layout change (issue 10).
//!
//! Each case runs one command on a bundled netlist, a test fixture or a `gen`
//! deck and compares its whole standard output, byte for byte, with the
//! snapshot under `tests/snapshots/layout__*.snap`. A refactor that moves code
//! must leave these unchanged; a commit that changes one on purpose says why
//! (`cargo insta review`, then the reason in the commit message).
//!
//! Tolerance: none. The outputs are printed with a fixed number of digits,
//! and the same binary on the same input is deterministic (no timings, no
//! thread-dependent reductions in these outputs), so any difference is a
//! behaviour change.

mod common;

use common::{run, run_in};
use std::path::Path;

/// A test fixture as a path relative to the repository root, where [`run`]
/// runs the binary (so that messages naming the file are the same in every
/// checkout).
fn fixture(name: &str) -> String {
    format!("tests/fixtures/{name}")
}

/// A bundled paper netlist, relative to the repository root.
fn paper(name: &str) -> String {
    format!("netlists/paper/{name}")
}

/// Exit code, standard output and standard error of a run, as one text.
fn capture(r: common::Run) -> String {
    format!(
        "exit {}\n--- stdout ---\n{}--- stderr ---\n{}",
        r.code, r.stdout, r.stderr
    )
}

/// Runs `args` in the repository root and captures it, asserting `code`.
fn out(args: &[&str], code: i32) -> String {
    let r = run(args);
    r.code(code);
    capture(r)
}

/// Writes the `gen` decks used below into `dir`.
fn gen_decks(dir: &Path) {
    for args in [
        &[
            "gen",
            "random",
            "--nodes",
            "300",
            "--avg-degree",
            "3",
            "--seed",
            "7",
            "--sources",
            "2",
            "-o",
            "random.cir",
        ][..],
        &[
            "gen",
            "random",
            "--nodes",
            "200",
            "--families",
            "power,deadzone",
            "--seed",
            "3",
            "--sources",
            "2",
            "-o",
            "mixed.cir",
        ][..],
        &[
            "gen",
            "grid",
            "--rows",
            "12",
            "--cols",
            "12",
            "--families",
            "power,linear",
            "-o",
            "grid.cir",
        ][..],
    ] {
        run_in(dir, args).ok();
    }
}

#[test]
fn op_json_on_fixtures_and_paper_netlists() {
    let mut cases: Vec<(String, String)> = [
        "net.cir",
        "bridge.cir",
        "families.cir",
        "grounded-monotone.cir",
        "negative-edge.cir",
        "tunnel-fold.cir",
        "floating-injection.cir",
    ]
    .iter()
    .map(|n| (n.to_string(), fixture(n)))
    .collect();
    for n in ["cocontent.cir", "example1.cir", "sec5.cir"] {
        cases.push((format!("paper-{n}"), paper(n)));
    }
    for (name, path) in cases {
        let r = run(&["op", "--json", &path]);
        // Keep failures too: their exit code and message are behaviour.
        insta::assert_snapshot!(format!("op_{name}"), capture(r));
    }
}

#[test]
fn op_json_on_gen_decks() {
    let dir = tempfile::tempdir().expect("temporary directory");
    gen_decks(dir.path());
    for deck in ["random.cir", "mixed.cir", "grid.cir"] {
        let r = run_in(dir.path(), &["op", "--json", deck]);
        insta::assert_snapshot!(format!("op_gen_{deck}"), capture(r));
    }
}

#[test]
fn dc_sweep_csv() {
    let sec5 = fixture("net.cir");
    insta::assert_snapshot!(
        "sweep_net_v1_v4",
        out(
            &["dc", "sweep", "v1", "v4", "-100", "100", &sec5, "--points", "81"],
            0
        )
    );
    insta::assert_snapshot!(
        "sweep_net_without_re14",
        out(
            &[
                "dc",
                "sweep",
                "v1",
                "v4",
                "-100",
                "100",
                &sec5,
                "--without",
                "Re14",
                "--points",
                "61"
            ],
            0
        )
    );
    let ex1 = paper("example1-deadzone.cir");
    insta::assert_snapshot!(
        "sweep_example1_deadzone_v2_v1",
        out(
            &["dc", "sweep", "v2", "v1", "-10", "10", &ex1, "--points", "81"],
            0
        )
    );
    let tunnel = fixture("tunnel-fold.cir");
    let r = run(&[
        "dc", "sweep", "p", "q", "-1", "1", &tunnel, "--points", "41",
    ]);
    insta::assert_snapshot!("sweep_tunnel_fold", capture(r));
    insta::assert_snapshot!(
        "dc_dot_dc_card",
        out(&["dc", &fixture("net-with-dot-dc.cir")], 0)
    );
}

#[test]
fn dc_sweep_csv_on_gen_deck() {
    let dir = tempfile::tempdir().expect("temporary directory");
    gen_decks(dir.path());
    let r = run_in(
        dir.path(),
        &[
            "dc",
            "sweep",
            "n1",
            "n150",
            "-10",
            "10",
            "random.cir",
            "--points",
            "41",
        ],
    );
    insta::assert_snapshot!("sweep_gen_random", capture(r));
}

#[test]
fn tran_csv() {
    let sec5 = paper("sec5.cir");
    insta::assert_snapshot!(
        "tran_sec5_grid",
        out(&["tran", &sec5, "--tstop", "40", "--tstep", "1"], 0)
    );
    insta::assert_snapshot!(
        "tran_sec5_steps",
        out(
            &["tran", &sec5, "--tstop", "5", "--steps", "--nodes", "v1,v4"],
            0
        )
    );
    for n in ["example1.cir", "example1-deadzone.cir", "cocontent.cir"] {
        let r = run(&["tran", &paper(n), "--tstop", "10", "--tstep", "0.5"]);
        insta::assert_snapshot!(format!("tran_paper_{n}"), capture(r));
    }
    let fam = fixture("families.cir");
    let r = run(&["tran", &fam, "--tstop", "1e-4", "--tstep", "5e-6"]);
    insta::assert_snapshot!("tran_families", capture(r));
}

#[test]
fn tran_csv_on_gen_deck() {
    let dir = tempfile::tempdir().expect("temporary directory");
    gen_decks(dir.path());
    for (deck, nodes) in [
        ("random.cir", "n1,n2,n17"),
        ("grid.cir", "n1_1,n6_6,n12_12"),
    ] {
        let r = run_in(
            dir.path(),
            &[
                "tran", deck, "--tstop", "5", "--tstep", "0.25", "--nodes", nodes,
            ],
        );
        insta::assert_snapshot!(format!("tran_gen_{deck}"), capture(r));
    }
}
