//! `.meas tran` and `.save` end to end: the deck `tests/fixtures/measure.cir`
//! (an RC low-pass driven by a PULSE, one card per measurement form) through
//! sncircuit and, when it is installed, ngspice.

mod common;

use common::*;
use std::collections::BTreeMap;
use std::process::{Command, Stdio};

/// `name = value [key= value…]` lines → name → numbers.
fn lines(text: &str) -> BTreeMap<String, Vec<f64>> {
    let mut out = BTreeMap::new();
    for l in text.lines() {
        let Some((name, rest)) = l.split_once('=') else {
            continue;
        };
        let name = name.trim();
        if name.is_empty() || name.contains(' ') || rest.contains("failed") {
            continue;
        }
        let nums: Vec<f64> = rest
            .split_whitespace()
            .filter_map(|w| w.trim_end_matches('=').parse().ok())
            .collect();
        if !nums.is_empty() {
            out.insert(name.to_string(), nums);
        }
    }
    out
}

fn ours() -> (
    BTreeMap<String, Vec<f64>>,
    Run,
    std::path::PathBuf,
    tempfile::TempDir,
) {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("m.csv");
    let r = run(&["-q", "tran", s(&fixture("measure.cir")), "-o", s(&csv)]);
    r.ok();
    (lines(&r.stderr), r, csv, dir)
}

#[test]
fn every_form_is_printed_and_save_chooses_the_columns() {
    let (m, r, csv, _dir) = ours();
    for name in [
        "vat", "t50", "tfall", "vavg", "vmax", "vmin", "vpp", "vrms", "vint", "tdelay",
    ] {
        assert!(m.contains_key(name), "no `{name}` line in:\n{}", r.stderr);
    }
    // ngspice's layout: 20-column name, two blanks, %e; `when` with five
    // decimals and a sign column.
    assert!(
        r.stderr.contains("\nvmax                =  7.92048"),
        "{}",
        r.stderr
    );
    assert!(
        r.stderr.contains("t50                 =   1.74356e-03"),
        "{}",
        r.stderr
    );
    // Closed form of the pulse response at 2 ms (tests/waveforms.rs): 0.61310.
    assert!((m["vat"][0] - 0.613098).abs() < 2e-6, "{:?}", m["vat"]);
    // pp is max − min over the run; max's `at=` lies in the hold.
    assert!((m["vpp"][0] - (m["vmax"][0] - 0.0)).abs() < 1e-12);
    assert!(m["vmax"][1] > 2.6e-3 && m["vmax"][1] < 2.7e-3);
    // tdelay = targ − trig, and targ is t50 (same condition). The three
    // are printed with 7 significant digits: each carries a rounding error
    // of up to half a unit in its last place (≤ 5e-10 s for the ~1e-3 s
    // targ), so the printed difference agrees within 1e-9 s.
    assert!((m["tdelay"][0] - (m["tdelay"][1] - m["tdelay"][2])).abs() < 1e-9);
    // (t50 is printed with five decimals: 5e-9 s.)
    assert!((m["tdelay"][1] - m["t50"][0]).abs() < 1e-8);
    // `.save v(out)` without --nodes: only that column.
    let head = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(head.lines().next(), Some("time,V(out)"));
}

#[test]
fn measurements_agree_with_ngspice() {
    let ok = Command::new("ngspice")
        .arg("--version")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        println!("SKIPPED: ngspice not found on PATH");
        return;
    }
    let deck = fixture("measure.cir");
    let o = Command::new("ngspice")
        .args(["-b", s(&deck)])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let ng = lines(&String::from_utf8_lossy(&o.stdout));
    let (us, _, _, _dir) = ours();
    for (name, tol) in [
        // Both at reltol 1e-6 with 1 µs steps; sncircuit measures on its
        // 1 µs output grid, ngspice on its own time points. Measured
        // differences: ≤ 4e-7 relative for values and crossing times; the
        // average differs by 9e-5 because ngspice ends the window at its
        // next time point (to = 4.0005 ms); max's position by one step.
        ("vat", 1e-5),
        ("t50", 1e-5),
        ("tfall", 1e-5),
        ("vavg", 2e-4),
        ("vmax", 1e-5),
        ("vmin", 1e-5),
        ("vpp", 1e-5),
        ("vrms", 1e-5),
        ("vint", 1e-5),
        ("tdelay", 1e-5),
    ] {
        let (a, b) = (ng[name][0], us[name][0]);
        assert!(
            (a - b).abs() <= tol * a.abs(),
            "{name}: ngspice {a:e}, sncircuit {b:e}"
        );
    }
}
