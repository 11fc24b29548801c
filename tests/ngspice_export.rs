//! ngspice acceptance of `sncircuit export --ngspice`: every bundled paper
//! netlist, a fixture with every edge family and generated random decks are
//! exported and run through `ngspice -b`, which must not report a parse or
//! syntax error. Runtime failures of ngspice's Newton iteration on power
//! laws at zero tension ("out of range for pow") are not parse errors: that
//! ngspice accepts the deck is what is tested. Where ngspice can solve the
//! deck, its answer is compared with sncircuit's.
//!
//! Without `ngspice` on PATH every test prints "SKIPPED: ngspice not found"
//! and passes.

mod common;

use common::*;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Per-deck limit for one ngspice run.
const TIMEOUT: Duration = Duration::from_secs(60);

/// What ngspice prints for decks it cannot read (checked case-insensitively).
const PARSE_ERRORS: &[&str] = &[
    "error on line",
    "unknown",
    "syntax error",
    "no such function",
    "could not find",
    "can't find",
];

macro_rules! require_ngspice {
    () => {
        if !ngspice_available() {
            println!("SKIPPED: ngspice not found on PATH (install ngspice 39 to run the export acceptance tests)");
            return;
        }
    };
}

/// Output (stdout then stderr) of `ngspice -b DECK`, run in the deck's
/// directory and killed after `TIMEOUT`.
fn ngspice(deck: &Path) -> String {
    let dir = deck.parent().unwrap();
    let stem = deck.file_name().unwrap().to_string_lossy().into_owned();
    let out_path = dir.join(format!("{stem}.stdout"));
    let err_path = dir.join(format!("{stem}.stderr"));
    let mut child = Command::new("ngspice")
        .arg("-b")
        .arg(deck.file_name().unwrap())
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out_path).unwrap())
        .stderr(std::fs::File::create(&err_path).unwrap())
        .spawn()
        .expect("ngspice starts");
    let start = Instant::now();
    loop {
        if child.try_wait().expect("ngspice status").is_some() {
            break;
        }
        if start.elapsed() > TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            panic!(
                "ngspice -b {} did not finish within {TIMEOUT:?}",
                deck.display()
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut text = std::fs::read_to_string(&out_path).unwrap();
    text.push_str(&std::fs::read_to_string(&err_path).unwrap());
    text
}

/// The lines of an ngspice output that report a parse/syntax error.
fn parse_errors(output: &str) -> Vec<String> {
    output
        .lines()
        .filter(|l| {
            let l = l.to_lowercase();
            PARSE_ERRORS.iter().any(|p| l.contains(p))
        })
        .map(str::to_string)
        .collect()
}

#[track_caller]
fn assert_accepted(deck: &Path, output: &str) {
    let errs = parse_errors(output);
    assert!(
        errs.is_empty(),
        "ngspice rejected {}:\n{}\n--- deck ---\n{}\n--- ngspice ---\n{output}",
        deck.display(),
        errs.join("\n"),
        std::fs::read_to_string(deck).unwrap()
    );
    assert!(
        output.contains("Circuit: "),
        "ngspice did not load {}:\n{output}",
        deck.display()
    );
}

/// `sncircuit export --ngspice NETLIST -o OUT [extra…]`.
fn export(netlist: &Path, out: &Path, extra: &[&str]) {
    let mut args = vec!["export", "--ngspice", s(netlist), "-o", s(out)];
    args.extend_from_slice(extra);
    run(&args).ok();
    let text = std::fs::read_to_string(out).unwrap();
    assert!(text.trim_end().ends_with(".end"), "{text}");
}

/// Removes the `.print` cards the export adds for `ngspice -b` (the tests
/// here bring their own `.control` block, or only check that the deck
/// parses; printing every node of a transient doubles ngspice's time).
fn strip_print(deck: &Path) {
    let text = std::fs::read_to_string(deck).unwrap();
    let kept: String = text
        .lines()
        .filter(|l| !l.to_ascii_lowercase().starts_with(".print"))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(deck, kept).unwrap();
}

/// Inserts a `.control` block before the deck's final `.end` (and drops the
/// `.print` cards, which the control block replaces).
fn with_control(deck: &Path, body: &str) {
    strip_print(deck);
    let text = std::fs::read_to_string(deck).unwrap();
    let k = text.trim_end().rfind("\n.end").expect("a final .end card");
    let new = format!("{}\n.control\n{body}\n.endc\n.end\n", &text[..k]);
    std::fs::write(deck, new).unwrap();
}

/// Inserts extra cards after the deck's title line.
fn with_cards(deck: &Path, cards: &str) {
    let text = std::fs::read_to_string(deck).unwrap();
    let (title, rest) = text.split_once('\n').unwrap();
    std::fs::write(deck, format!("{title}\n{cards}\n{rest}")).unwrap();
}

/// The values printed by `print NAME …` as `NAME = VALUE` lines.
fn printed(output: &str, name: &str) -> f64 {
    let prefix = format!("{name} = ");
    output
        .lines()
        .find_map(|l| l.trim().strip_prefix(prefix.as_str()))
        .unwrap_or_else(|| panic!("ngspice did not print {name}:\n{output}"))
        .trim()
        .parse()
        .unwrap()
}

/// The decks of the acceptance test: the paper netlists, every edge family,
/// and two generated random graphs (power laws; all families with negative
/// edges and sources).
fn acceptance_decks(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut v = paper_netlists();
    for f in [
        "families.cir",
        "grounded-monotone.cir",
        "net-with-dot-dc.cir",
        "bridge.cir",
    ] {
        v.push(fixture(f));
    }
    let r1 = dir.join("random-power.cir");
    run(&[
        "gen",
        "random",
        "--nodes",
        "1000",
        "--avg-degree",
        "3",
        "--seed",
        "5",
        "-o",
        s(&r1),
    ])
    .ok();
    let r2 = dir.join("random-mixed.cir");
    run(&[
        "gen",
        "random",
        "--nodes",
        "200",
        "--avg-degree",
        "3",
        "--seed",
        "3",
        "--families",
        "linear,power,deadzone,tanh,chua,tunnel,josephson",
        "--negative-fraction",
        "0.2",
        "--sources",
        "3",
        "-o",
        s(&r2),
    ])
    .ok();
    v.push(r1);
    v.push(r2);
    v
}

/// The checker itself catches broken decks (so that the tests below can fail).
#[test]
fn parse_error_detection_works() {
    require_ngspice!();
    let dir = tempfile::tempdir().unwrap();
    let broken = [
        "c_a a 0 1\nb1 a 0 I={foo(V(a,0))}\nr1 a 0 1k\n",
        "c_a a 0 1\nb1 a 0 I={3*(V(a)}\nr1 a 0 1k\n",
        "c_a a 0 1\nq1 a 0 b\nr1 a 0 1k\n",
    ];
    for (k, body) in broken.iter().enumerate() {
        let deck = dir.path().join(format!("broken{k}.cir"));
        std::fs::write(&deck, format!("Broken deck\n{body}.tran 0.1 1\n.end\n")).unwrap();
        let out = ngspice(&deck);
        assert!(
            !parse_errors(&out).is_empty(),
            "not flagged:\n{body}\n--- ngspice ---\n{out}"
        );
    }
}

/// Each exported deck as written: ngspice loads it without a parse error.
/// (The `.print` cards are removed, so ngspice's batch mode runs only the
/// `.op` cards; `tests/output.rs` runs an exported deck as written.)
#[test]
fn exported_decks_parse_in_ngspice() {
    require_ngspice!();
    let dir = tempfile::tempdir().unwrap();
    let decks = acceptance_decks(dir.path());
    for net in &decks {
        for (tag, extra) in [("plain", &[][..]), ("lin", &["--linearize", "1e-6"][..])] {
            let name = format!(
                "{}-{tag}-ngspice.cir",
                net.file_stem().unwrap().to_string_lossy()
            );
            let deck = dir.path().join(name);
            export(net, &deck, extra);
            strip_print(&deck);
            let out = ngspice(&deck);
            assert_accepted(&deck, &out);
        }
    }
}

/// The paper decks with a `.control` block that runs their analyses.
#[test]
fn exported_paper_decks_run_in_ngspice() {
    require_ngspice!();
    let dir = tempfile::tempdir().unwrap();
    for net in paper_netlists() {
        let deck = dir.path().join(format!(
            "{}-run.cir",
            net.file_stem().unwrap().to_string_lossy()
        ));
        export(&net, &deck, &[]);
        shorten_tran(&deck, 1.0);
        with_control(&deck, "run");
        let out = ngspice(&deck);
        assert_accepted(&deck, &out);
    }
}

/// Cuts the stop time of the deck's `.tran` card to at most `tmax`. This test
/// checks that ngspice accepts the exported deck and runs its analyses to the
/// end, not the waveform: section V's `.tran 0.01 40` at the deck's
/// tolerances takes ngspice 59 s of CPU on the CI machine (measured), 3 min
/// of wall time when the machine is shared, past the 60 s limit.
fn shorten_tran(deck: &Path, tmax: f64) {
    let text = std::fs::read_to_string(deck).unwrap();
    let new: String = text
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            if f.len() >= 3 && f[0].eq_ignore_ascii_case(".tran") {
                if let Ok(stop) = f[2].parse::<f64>() {
                    if stop > tmax {
                        let mut g: Vec<String> = f.iter().map(|s| s.to_string()).collect();
                        g[2] = format!("{tmax}");
                        return format!("{}\n", g.join(" "));
                    }
                }
            }
            format!("{l}\n")
        })
        .collect();
    std::fs::write(deck, new).unwrap();
}

/// Final potentials of a transient: sncircuit's and ngspice's on the
/// exported deck (`extra` are export options).
fn final_potentials(net: &Path, extra: &[&str], dir: &Path) -> Vec<(String, f64, f64)> {
    let csv = dir.join("ours.csv");
    let ours = run(&["-q", "tran", s(net), "-o", s(&csv), "--json"]).json();
    let ours: Vec<(String, f64)> = ours["final_potentials"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (p[0].as_str().unwrap().to_string(), p[1].as_f64().unwrap()))
        .collect();
    let deck = dir.join(format!(
        "{}-final.cir",
        net.file_stem().unwrap().to_string_lossy()
    ));
    export(net, &deck, extra);
    let mut body = String::from("set numdgt=12\nrun\nlet last = length(time) - 1\n");
    for (k, (n, _)) in ours.iter().enumerate() {
        body.push_str(&format!("let f{k} = v({n})[last]\n"));
    }
    body.push_str("print");
    for k in 0..ours.len() {
        body.push_str(&format!(" f{k}"));
    }
    with_control(&deck, &body);
    let out = ngspice(&deck);
    assert_accepted(&deck, &out);
    ours.into_iter()
        .enumerate()
        .map(|(k, (n, y))| (n, y, printed(&out, &format!("f{k}"))))
        .collect()
}

/// Example 1 (linear and dead-zone edges, which ngspice handles): ngspice
/// ends where sncircuit does — agreement at −1/3, or the two dead-zone
/// clusters.
#[test]
fn example1_final_state_matches_ngspice() {
    require_ngspice!();
    let dir = tempfile::tempdir().unwrap();
    for f in ["example1.cir", "example1-deadzone.cir"] {
        for (n, ours, theirs) in final_potentials(&paper(f), &[], dir.path()) {
            assert!(
                (ours - theirs).abs() < 1e-3,
                "{f}: V({n}) = {ours} (sncircuit) vs {theirs} (ngspice)"
            );
        }
    }
}

/// Section V with the power laws linearised for |v| < 1e-6 (the surgery
/// ngspice needs at zero tension): ngspice reaches the agreement at 2 V.
#[test]
fn sec5_linearized_reaches_agreement_in_ngspice() {
    require_ngspice!();
    let dir = tempfile::tempdir().unwrap();
    let fp = final_potentials(&paper("sec5.cir"), &["--linearize", "1e-6"], dir.path());
    assert_eq!(fp.len(), 11);
    for (n, ours, theirs) in fp {
        assert!((ours - 2.0).abs() < 1e-6, "V({n}) = {ours} (sncircuit)");
        assert!((theirs - 2.0).abs() < 1e-4, "V({n}) = {theirs} (ngspice)");
    }
}

const OP_CONTROL: &str = "set numdgt=12\nop\nlet dv = v(v1)-v(v3)\nlet iv = i(ve3)\nprint dv iv";

/// ngspice's `.op` of the exported cocontent deck: 3 V between v1 and v3 and
/// 1 A through the source (SPICE sign: −1 A, into the + terminal).
///
/// The network has no DC path to ground. The export adds
/// `.options rshunt=1e12` for such decks; without it ngspice's matrix was
/// singular and its pseudo-transient fallback printed i(ve3) = −1.12499 A.
#[test]
fn cocontent_op_in_ngspice() {
    require_ngspice!();
    let dir = tempfile::tempdir().unwrap();
    let deck = dir.path().join("cocontent-op.cir");
    export(&paper("cocontent.cir"), &deck, &[]);
    with_control(&deck, OP_CONTROL);
    let out = ngspice(&deck);
    assert_accepted(&deck, &out);
    approx::assert_abs_diff_eq!(printed(&out, "dv"), 3.0, epsilon = 1e-6);
    approx::assert_abs_diff_eq!(printed(&out, "iv"), -1.0, epsilon = 1e-6);
}

/// The same with a DC reference added by the test (`rshunt` ties every node
/// to ground through 1 TΩ): the exported circuit itself is right.
#[test]
fn cocontent_op_in_ngspice_with_a_dc_reference() {
    require_ngspice!();
    let dir = tempfile::tempdir().unwrap();
    let deck = dir.path().join("cocontent-op-rshunt.cir");
    export(&paper("cocontent.cir"), &deck, &[]);
    with_cards(&deck, ".options rshunt=1e12");
    with_control(&deck, OP_CONTROL);
    let out = ngspice(&deck);
    assert_accepted(&deck, &out);
    approx::assert_abs_diff_eq!(printed(&out, "dv"), 3.0, epsilon = 1e-6);
    approx::assert_abs_diff_eq!(printed(&out, "iv"), -1.0, epsilon = 1e-6);
    // And sncircuit's own answer.
    let v = run(&["op", "--json", "netlists/paper/cocontent.cir"]).json();
    approx::assert_relative_eq!(
        v["voltage_sources"][0][1].as_f64().unwrap(),
        1.0,
        max_relative = 1e-9
    );
}

/// A grounded network of monotone edges (linear, power with α > 1, dead
/// zone with m=2, tanh, pwl, a B-source expression) and both kinds of
/// source has one operating point: ngspice's on the exported deck is ours.
#[test]
fn grounded_operating_point_matches_ngspice() {
    require_ngspice!();
    let dir = tempfile::tempdir().unwrap();
    let net = fixture("grounded-monotone.cir");
    let ours = run(&["op", "--json", s(&net)]).json();
    let nodes: Vec<(String, f64)> = ours["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (p[0].as_str().unwrap().to_string(), p[1].as_f64().unwrap()))
        .collect();
    assert_eq!(nodes.len(), 5);
    let deck = dir.path().join("grounded-op.cir");
    export(&net, &deck, &[]);
    let mut body = String::from("set numdgt=12\nop\n");
    for (k, (n, _)) in nodes.iter().enumerate() {
        body.push_str(&format!("let p{k} = v({n})\n"));
    }
    body.push_str("print");
    for k in 0..nodes.len() {
        body.push_str(&format!(" p{k}"));
    }
    with_control(&deck, &body);
    let out = ngspice(&deck);
    assert_accepted(&deck, &out);
    for (k, (n, y)) in nodes.iter().enumerate() {
        let theirs = printed(&out, &format!("p{k}"));
        assert!(
            (y - theirs).abs() <= 1e-6 * y.abs().max(1.0),
            "V({n}) = {y} (sncircuit) vs {theirs} (ngspice)"
        );
    }
}
