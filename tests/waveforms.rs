//! Time-dependent sources (PULSE, SIN, EXP, PWL) end to end: parsing, the
//! DC value for `op`, the transient against closed forms, its breakpoints,
//! and the same decks run through ngspice.
//!
//! The ngspice comparisons print "SKIPPED: ngspice not found" and pass when
//! ngspice is not on PATH.

mod common;

use common::*;
use std::process::{Command, Stdio};

fn write(dir: &std::path::Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// RC low-pass (τ = 1 ms) driven by a PULSE: its response has a closed form
/// piece by piece (ramp, hold, ramp down, decay).
const PULSE_RC: &str = "\
pulse into an RC low-pass
V1 in 0 DC 3 PULSE(0 1 1m 0.1m 0.2m 1.5m 5m)
R1 in out 1k
C1 out 0 1u
.options reltol=1e-6 vntol=1e-9
.tran 0.05m 4m
.end
";

/// Exact response of τ·y' = u − y, y(0) = 0, to that pulse.
fn pulse_rc_exact(t: f64) -> f64 {
    let tau = 1e-3;
    let (td, tr, pw, tf) = (1e-3, 1e-4, 1.5e-3, 2e-4);
    // Over a ramp u = a + s·(t − t0) from y0: y = u − s·τ + (y0 − a + s·τ)·e^{−(t−t0)/τ}.
    let seg = |y0: f64, a: f64, s: f64, dt: f64| {
        a + s * dt - s * tau + (y0 - a + s * tau) * (-dt / tau).exp()
    };
    if t <= td {
        return 0.0;
    }
    let t1 = td + tr;
    if t <= t1 {
        return seg(0.0, 0.0, 1.0 / tr, t - td);
    }
    let y1 = seg(0.0, 0.0, 1.0 / tr, tr);
    let t2 = t1 + pw;
    if t <= t2 {
        return seg(y1, 1.0, 0.0, t - t1);
    }
    let y2 = seg(y1, 1.0, 0.0, pw);
    let t3 = t2 + tf;
    if t <= t3 {
        return seg(y2, 1.0, -1.0 / tf, t - t2);
    }
    let y3 = seg(y2, 1.0, -1.0 / tf, tf);
    seg(y3, 0.0, 0.0, t - t3)
}

#[test]
fn pulse_rc_matches_the_closed_form() {
    let dir = tempfile::tempdir().unwrap();
    let deck = write(dir.path(), "p.cir", PULSE_RC);
    let out = dir.path().join("p.csv");
    run(&["-q", "tran", s(&deck), "-o", s(&out)]).ok();
    let csv = Csv::read(&out);
    let (t, vin, vout) = (
        csv.column("time"),
        csv.column("V(in)"),
        csv.column("V(out)"),
    );
    assert_eq!(t.len(), 81);
    let mut worst: f64 = 0.0;
    for k in 0..t.len() {
        worst = worst.max((vout[k] - pulse_rc_exact(t[k])).abs());
    }
    // reltol 1e-6, vntol 1e-9: each step's truncation error is held below
    // trtol·reltol·|y| ≤ 7e-6 V, and on this slow node (τ = 20 steps of
    // tmax) the local errors add up over ~40 steps: ≤ 2.8e-4 V. Measured:
    // 1.34e-4 V, at the end of the hold. Within 1e-6 V right after the
    // rising corners (1.05 ms, 1.2 ms), which checks the restart there.
    assert!(worst < 3e-4, "V(out) off the closed form by {worst:e} V");
    for (tk, want) in [(1.05e-3, 1e-6), (1.2e-3, 2e-6)] {
        let k = t.iter().position(|x| (x - tk).abs() < 1e-12).unwrap();
        let e = (vout[k] - pulse_rc_exact(tk)).abs();
        assert!(e < want, "V(out)({tk}) off by {e:e} V");
    }
    // The source node follows the waveform exactly (it is a voltage source).
    for (tk, v) in t.iter().zip(&vin) {
        let exact = if *tk <= 1e-3 {
            0.0
        } else if *tk <= 1.1e-3 {
            (tk - 1e-3) / 1e-4
        } else if *tk <= 2.6e-3 {
            1.0
        } else if *tk <= 2.8e-3 {
            1.0 - (tk - 2.6e-3) / 2e-4
        } else {
            0.0
        };
        assert!(
            (v - exact).abs() < 1e-12,
            "V(in)({tk}) = {v}, expected {exact}"
        );
    }
}

#[test]
fn transient_lands_on_every_corner() {
    let dir = tempfile::tempdir().unwrap();
    let deck = write(dir.path(), "p.cir", PULSE_RC);
    let out = dir.path().join("p.csv");
    run(&["-q", "tran", "--steps", s(&deck), "-o", s(&out)]).ok();
    let t = Csv::read(&out).column("time");
    for corner in [1e-3, 1.1e-3, 2.6e-3, 2.8e-3] {
        let hit = t.iter().any(|x| (x - corner).abs() <= 1e-15);
        assert!(hit, "no accepted step at the corner t = {corner}");
    }
}

#[test]
fn op_uses_the_dc_value_and_tran_starts_from_t0() {
    let dir = tempfile::tempdir().unwrap();
    let deck = write(dir.path(), "p.cir", PULSE_RC);
    // `op`: the DC value 3 V (SPICE: DC value when given).
    let r = run(&["op", "--json", s(&deck)]);
    r.ok();
    let j = r.json();
    assert_eq!(j["nodes"][1][0], "out");
    assert_eq!(
        j["nodes"][1][1].as_f64(),
        Some(3.0),
        "op holds out at the DC value"
    );
    // tran: starts from the waveform at t = 0 (0 V), not from 3 V.
    let out = dir.path().join("p.csv");
    run(&["-q", "tran", s(&deck), "-o", s(&out)]).ok();
    assert_eq!(Csv::read(&out).column("V(out)")[0], 0.0);
}

#[test]
fn waveform_errors_are_located() {
    let dir = tempfile::tempdir().unwrap();
    let deck = write(
        dir.path(),
        "bad.cir",
        "bad\nV1 a 0 PWL(0 0 1m 1 0.5m 2)\nR1 a 0 1k\n",
    );
    run(&["check", s(&deck)])
        .code(2)
        .stderr_has("bad.cir:2:8")
        .stderr_has("E0240")
        .stderr_has("pwl times must not decrease");
    let deck = write(dir.path(), "bad2.cir", "bad\nV1 a 0 PULSE(0)\nR1 a 0 1k\n");
    run(&["check", s(&deck)])
        .code(2)
        .stderr_has("PULSE takes 2 to 8 arguments, found 1");
    let deck = write(
        dir.path(),
        "bad3.cir",
        "bad\nV1 a 0 SFFM(0 1 1k 5 1)\nR1 a 0 1k\n",
    );
    run(&["check", s(&deck)])
        .code(2)
        .stderr_has("`SFFM` sources are not supported");
}

/// Every waveform kind, each into its own RC (explicit capacitors on every
/// node that is not a source node, so the two tools solve the same network;
/// sncircuit's 1 F default would otherwise apply). One deck text for both
/// tools: sncircuit ignores the `.control` block (warning W0101).
const ALL_WAVES: &str = "\
every waveform
V1 in 0 PULSE(0 1 1m 0.1m 0.2m 2m 5m)
R1 in out 1k
C1 out 0 1u
I1 0 mid SIN(0 1m 200 0.5m 50 30)
R2 mid 0 2k
C2 mid 0 2u
V3 p 0 DC 0.5 PWL(0 0 1m 1 2m 0 3m 1) r=1m
R3 p q 1k
C3 q 0 1u
V4 e 0 EXP(0 2 1m 0.5m 4m 1m)
R4 e f 1k
C4 f 0 0.5u
.options reltol=1e-6 vntol=1e-9
.tran 0.05m 10m 0 5u
.control
run
linearize
wrdata ng.txt v(out) v(mid) v(q) v(f)
.endc
.end
";

#[test]
fn every_waveform_agrees_with_ngspice() {
    if !ngspice_available() {
        println!("SKIPPED: ngspice not found on PATH");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let deck = write(dir.path(), "w.cir", ALL_WAVES);
    // ngspice -b exits with 1 after a `.control` run ("no simulations
    // run" refers to the deck's own analyses): its data file is the test.
    let o = Command::new("ngspice")
        .args(["-b", "w.cir"])
        .current_dir(dir.path())
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(
        dir.path().join("ng.txt").exists(),
        "ngspice wrote no data:\n{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    let ng: Vec<Vec<f64>> = std::fs::read_to_string(dir.path().join("ng.txt"))
        .unwrap()
        .lines()
        .map(|l| l.split_whitespace().map(|w| w.parse().unwrap()).collect())
        .collect();
    let out = dir.path().join("w.csv");
    run(&["-q", "tran", s(&deck), "-o", s(&out)]).ok();
    let csv = Csv::read(&out);
    let t = csv.column("time");
    assert_eq!(t.len(), ng.len(), "both tools on the 0.05 ms grid");
    for (j, node) in ["out", "mid", "q", "f"].iter().enumerate() {
        let ours = csv.column(&format!("V({node})"));
        let mut worst: f64 = 0.0;
        for (k, row) in ng.iter().enumerate() {
            assert!((row[0] - t[k]).abs() < 1e-12);
            worst = worst.max((row[2 * j + 1] - ours[k]).abs());
        }
        // Both integrate at reltol 1e-6, vntol 1e-9 with steps ≤ 5 µs;
        // ngspice's `linearize` adds up to h²/8·|ÿ| ≈ 3e-6 V between its
        // points. Measured worst differences: 1.8e-5 V (out), 5.1e-6 V
        // (mid), 8.2e-6 V (q), 2.4e-5 V (f), on swings of 1–2 V.
        assert!(
            worst < 1e-4,
            "V({node}) differs from ngspice by {worst:e} V"
        );
    }
}

/// Capacitors between nodes (outside the paper's model, solved with the
/// capacitance matrix) next to grounded ones, driven by a PULSE and a SIN.
const FLOATING_CAPS: &str = "\
floating capacitors
V1 in 0 PULSE(0 1 0.2m 0.1m 0.1m 1m 3m)
R1 in a 1k
C1 a b 1u
R2 b 0 2k
Ca a 0 0.5u
Cb b 0 0.2u
C2 b c 0.3u
R3 c 0 1k
Cc c 0 0.1u
I1 0 c SIN(0 0.2m 1k)
.options reltol=1e-6 vntol=1e-9
.tran 0.02m 4m 0 2u
.control
run
linearize
wrdata ng.txt v(a) v(b) v(c)
.endc
.end
";

#[test]
fn floating_capacitors_agree_with_ngspice() {
    let dir = tempfile::tempdir().unwrap();
    let deck = write(dir.path(), "fc.cir", FLOATING_CAPS);
    // `check` says the deck leaves the paper's model, and why.
    let r = run(&["-q", "check", s(&deck)]);
    r.ok();
    assert!(
        r.stdout
            .contains("paper model no: capacitor `c1` is between nodes `a` and `b` (and 1 more)"),
        "{}",
        r.stdout
    );
    if !ngspice_available() {
        println!("SKIPPED: ngspice not found on PATH");
        return;
    }
    let _ = Command::new("ngspice")
        .args(["-b", "fc.cir"])
        .current_dir(dir.path())
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let ng: Vec<Vec<f64>> = std::fs::read_to_string(dir.path().join("ng.txt"))
        .expect("ngspice wrote its data")
        .lines()
        .map(|l| l.split_whitespace().map(|w| w.parse().unwrap()).collect())
        .collect();
    let out = dir.path().join("fc.csv");
    run(&["-q", "tran", s(&deck), "-o", s(&out)]).ok();
    let csv = Csv::read(&out);
    assert_eq!(csv.column("time").len(), ng.len());
    for (j, node) in ["a", "b", "c"].iter().enumerate() {
        let ours = csv.column(&format!("V({node})"));
        let worst = ng
            .iter()
            .zip(&ours)
            .map(|(row, v)| (row[2 * j + 1] - v).abs())
            .fold(0.0f64, f64::max);
        // Same tolerances as `every_waveform_agrees_with_ngspice`; measured
        // 7.8e-6 V (a), 6.6e-6 V (b), 7.5e-6 V (c) on swings of 0.2–0.7 V.
        assert!(
            worst < 5e-5,
            "V({node}) differs from ngspice by {worst:e} V"
        );
    }
}

#[test]
fn floating_capacitors_conserve_charge() {
    // No source, no path to ground except through capacitors: Σ C·y over
    // the grounded capacitors is conserved (a floating capacitor moves
    // charge between its nodes only). Exact up to rounding for BDF.
    let dir = tempfile::tempdir().unwrap();
    let deck = write(
        dir.path(),
        "q.cir",
        "q\nR1 a b 1\nC1 a b 2\nR2 b c 1\nC2 a c 0.5\nCa a 0 1\nCb b 0 3\nCc c 0 1\n\
         .ic V(a)=1 V(b)=-2 V(c)=4\n.tran 0.5 60\n",
    );
    let r = run(&[
        "tran",
        "--json",
        s(&deck),
        "-o",
        s(&dir.path().join("q.csv")),
    ]);
    r.ok();
    let j = r.json();
    let (q0, q1) = (
        j["charge_initial"].as_f64().unwrap(),
        j["charge_final"].as_f64().unwrap(),
    );
    assert_eq!(q0, 1.0 - 6.0 + 4.0);
    assert!((q1 - q0).abs() < 1e-12, "charge drifted from {q0} to {q1}");
    // And the network settled to one common value: q0 / Σ C = -1/5.
    let last = Csv::read(&dir.path().join("q.csv"));
    for n in ["a", "b", "c"] {
        let v = *last.column(&format!("V({n})")).last().unwrap();
        assert!(
            (v + 0.2).abs() < 1e-4,
            "V({n}) = {v} at t = 60, expected -0.2"
        );
    }
}
