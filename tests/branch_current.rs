//! Branch currents `i(vname)` in transient outputs (`.print`/`.save`,
//! `--nodes`, the rawfile and `--json`), against closed forms and, when it
//! is installed, against ngspice.
//!
//! The current through a voltage source is SPICE's: positive into the +
//! terminal, through the source, out of the − terminal (a source
//! delivering power reads negative). It includes the capacitor currents at
//! the source's nodes — sncircuit's default 1 F node capacitance too,
//! which is why the decks below give the driven node an explicit `C` card
//! wherever the source moves.
//!
//! Tolerances: the transient holds each step's local error below
//! trtol·(reltol·|y| + vntol) = 7·(1e-3·|y| + 1e-6) V (the defaults), so a
//! potential of order 1 V may be off by ~7e-3 V and a resistor current
//! (1 − v)/1 kΩ by ~7e-6 A; a capacitor current C·ẏ of a linear ramp is
//! exact in any BDF (it differentiates polynomials of its order exactly).

mod common;
mod meas_common;

use common::*;
use meas_common::*;
use std::path::Path;

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// RC charging from rest through a DC source: i(vin) = −(V/R)·e^(−t/RC)
/// (the 1 F default at `in` carries nothing: Vin is constant).
const RC: &str = "rc charging\nVin in 0 1\nR1 in out 1k\nC1 out 0 1u\n.ic v(out)=0\n\
                  .tran 0.1m 5m\n.print tran v(out) i(vin)\n\
                  .meas tran i05 find i(vin) at=0.5m\n.meas tran i2 find i(vin) at=2m\n\
                  .meas tran v1 find v(out) at=1m\n.end\n";

/// A 1 V/ms ramp into the default 1 F node `in`: during the ramp the source
/// charges that node with 1 F·1000 V/s = 1000 A on top of the RC's
/// (u − v)/R = 1 mA·(1 − e^(−t/RC)).
const RAMP: &str = "ramp into 1 F\nVin in 0 PWL(0 0 1m 1 2m 1)\nR1 in out 1k\nC1 out 0 1u\n\
                    .tran 0.1m 2m\n.print tran i(vin) v(out)\n.end\n";

/// A floating capacitor C2 from the ramped node to `out`: with Cout = C2 =
/// 1 µF and R = 1 kΩ, (C2 + Cout)·v̇ = C2·u̇ − v/R gives v = 1 − e^(−t/2ms)
/// and the source delivers Cin·u̇ + C2·(u̇ − v̇) = 1 µA + 1 mA − 0.5 mA·e^(−t/2ms).
const FLOAT: &str = "floating capacitor\nVin in 0 PWL(0 0 5m 5)\nCin in 0 1n\nC2 in out 1u\n\
                     Cout out 0 1u\nR1 out 0 1k\n.tran 0.1m 5m\n.save i(vin)\n\
                     .meas tran i1 find i(vin) at=1m\n.meas tran i4 find i(vin) at=4m\n.end\n";

fn tran_csv(dir: &Path, deck: &Path, extra: &[&str]) -> Csv {
    let out = dir.join("out.csv");
    let mut args = vec!["-q", "tran", s(deck), "-o", s(&out)];
    args.extend_from_slice(extra);
    run_in(dir, &args).ok();
    Csv::read(&out)
}

/// `.print tran v(out) i(vin)` chooses the columns, in card order; the
/// current follows −(1/1k)·e^(−t/1ms) within 1e-5 A (the resistor-current
/// allowance above, 7e-6 A, with margin), and at t = 0 (the initial
/// conditions, at rest) it is exactly −1 mA.
#[test]
fn rc_charging_current_follows_the_closed_form() {
    let dir = tempfile::tempdir().unwrap();
    let deck = write(dir.path(), "rc.cir", RC);
    let csv = tran_csv(dir.path(), &deck, &[]);
    assert_eq!(csv.header, ["time", "V(out)", "I(vin)"]);
    let (t, i) = (csv.column("time"), csv.column("I(vin)"));
    assert_eq!(t.len(), 51);
    assert_eq!(i[0], -1e-3);
    for (t, i) in t.iter().zip(&i) {
        let exact = -1e-3 * (-t / 1e-3).exp();
        assert!(
            (i - exact).abs() < 1e-5,
            "t = {t}: i(vin) = {i}, closed form {exact}"
        );
    }
}

/// The 1 F default node capacitance is part of the source's current:
/// −1000 A − 1 mA·(1 − e^(−t/1ms)) during the ramp (the 1000 A exact to
/// 1e-9 A relative rounding, the RC part within 1e-5 A), then −(1 − v)/R.
/// `--nodes` with `i(…)` picks the same column.
#[test]
fn a_ramp_charges_the_default_one_farad_node() {
    let dir = tempfile::tempdir().unwrap();
    let deck = write(dir.path(), "ramp.cir", RAMP);
    let csv = tran_csv(dir.path(), &deck, &[]);
    assert_eq!(csv.header, ["time", "I(vin)", "V(out)"]);
    let (t, i, v) = (
        csv.column("time"),
        csv.column("I(vin)"),
        csv.column("V(out)"),
    );
    for k in 0..t.len() {
        let exact = if t[k] > 1e-9 && t[k] < 1e-3 * (1.0 - 1e-9) {
            -1000.0 - 1e-3 * (1.0 - (-t[k] / 1e-3).exp())
        } else if t[k] > 1e-3 * (1.0 + 1e-9) {
            -(1.0 - v[k]) / 1e3
        } else {
            continue; // the corners: one-sided rates
        };
        assert!(
            (i[k] - exact).abs() < 1e-5 + 1e-9 * exact.abs(),
            "t = {}: i(vin) = {}, closed form {exact}",
            t[k],
            i[k]
        );
    }
    let again = tran_csv(dir.path(), &deck, &["--nodes", "out,I(vin)"]);
    assert_eq!(again.header, ["time", "V(out)", "I(vin)"]);
    assert_eq!(again.column("I(vin)"), i);
}

/// A floating capacitor's C·(ẏ_in − ẏ_out) reaches the source:
/// i(vin) = −(1.001 mA − 0.5 mA·e^(−t/2ms)) within 1e-5 A (the allowance
/// above applied to v̇'s 1 µF share). `.save i(vin)` alone: one column.
#[test]
fn a_floating_capacitor_current_reaches_the_source() {
    let dir = tempfile::tempdir().unwrap();
    let deck = write(dir.path(), "float.cir", FLOAT);
    let csv = tran_csv(dir.path(), &deck, &[]);
    assert_eq!(csv.header, ["time", "I(vin)"]);
    for (t, i) in csv.column("time").iter().zip(csv.column("I(vin)")) {
        if *t < 1e-9 {
            continue; // the initial point is at rest
        }
        let exact = -(1.001e-3 - 0.5e-3 * (-t / 2e-3).exp());
        assert!(
            (i - exact).abs() < 1e-5,
            "t = {t}: i(vin) = {i}, closed form {exact}"
        );
    }
}

/// A transient from the DC operating point stays there, and its current is
/// the one `op` reports (the same computation, `op`'s sign being the
/// current delivered: the negative), to the Newton tolerance 1e-9 A.
#[test]
fn the_operating_point_current_and_the_transient_agree() {
    let dir = tempfile::tempdir().unwrap();
    let deck = write(
        dir.path(),
        "div.cir",
        "divider\nV1 a 0 2\nR1 a b 1k\nR2 b 0 3k\n.tran 1m 10m\n.print tran i(v1)\n.end\n",
    );
    let op = run_in(dir.path(), &["op", s(&deck), "--json"]);
    op.ok();
    let delivered = op.json()["voltage_sources"][0][1].as_f64().unwrap();
    assert!((delivered - 0.5e-3).abs() < 1e-12, "{delivered}");
    let csv = tran_csv(dir.path(), &deck, &[]);
    for i in csv.column("I(v1)") {
        assert!((i + delivered).abs() < 1e-9, "{i} vs −{delivered}");
    }
}

/// The rawfile types the current column `current` (as ngspice labels it)
/// and names it `i(vin)`; `--json` lists the columns with their types and
/// the final current, −(1/1k)·e^(−5) within the 1e-5 A above.
#[test]
fn rawfile_and_json_carry_the_current_column() {
    let dir = tempfile::tempdir().unwrap();
    let deck = write(dir.path(), "rc.cir", RC);
    let raw = dir.path().join("rc.raw");
    let r = run_in(
        dir.path(),
        &[
            "-q",
            "tran",
            s(&deck),
            "-o",
            s(&raw),
            "--raw-format",
            "ascii",
            "--json",
        ],
    );
    r.ok();
    let text = std::fs::read_to_string(&raw).unwrap();
    assert!(
        text.contains("\t1\tv(out)\tvoltage\n\t2\ti(vin)\tcurrent\n"),
        "{text}"
    );
    let j = r.json();
    assert_eq!(j["columns"][1]["name"], "I(vin)");
    assert_eq!(j["columns"][1]["type"], "current");
    assert_eq!(j["columns"][0]["type"], "voltage");
    let last = j["final_currents"][0][1].as_f64().unwrap();
    assert!((last + 1e-3 * (-5.0f64).exp()).abs() < 1e-5, "{last}");
}

/// Bad names are clear errors: an `i(…)` of something that is not a voltage
/// source, on the command line and in a card.
#[test]
fn unknown_sources_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let deck = write(dir.path(), "rc.cir", RC);
    run_in(dir.path(), &["tran", s(&deck), "--nodes", "i(vx)"])
        .code(2)
        .stderr_has("no voltage source named `vx`");
    let bad = write(
        dir.path(),
        "bad.cir",
        "bad\nV1 a 0 1\nR1 a 0 1\n.save i(r1)\n.tran 1 2\n.end\n",
    );
    run_in(dir.path(), &["tran", s(&bad)])
        .stderr_has("i(r1): no voltage source named `r1`")
        .stderr_has("`r1` is not a voltage source");
}

/// The same currents from ngspice (trapezoidal rule, its own steps) read
/// by `.meas … find i(vin) at=…`: each integrator is within the allowance
/// above of the closed form, so they agree within 2·1e-5 A; the voltage
/// v(out) at 1 ms within 2e-3 V (measured: 7.6e-4 V; ngspice is 7e-5 V
/// from 1 − e^(−1), sncircuit's BDF2 7e-4 V).
#[test]
fn currents_agree_with_ngspice() {
    if !ngspice_available() {
        println!("SKIPPED: ngspice not found on PATH (install ngspice to cross-check i(vname))");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    for (name, text) in [("rc.cir", RC), ("float.cir", FLOAT)] {
        let deck = write(dir.path(), name, text);
        let r = run_in(dir.path(), &["-q", "tran", s(&deck), "-o", "x.csv"]);
        r.ok();
        let ours = measures(&r.stderr);
        let theirs = ngspice_measures(dir.path(), &deck, text);
        let cards: Vec<&str> = text
            .lines()
            .filter_map(|l| l.strip_prefix(".meas tran ")?.split_whitespace().next())
            .collect();
        assert!(cards.len() >= 2);
        for n in cards {
            let get = |v: &[(String, f64)]| v.iter().find(|x| x.0 == n).map(|x| x.1);
            let (Some(a), Some(b)) = (get(&ours), get(&theirs)) else {
                panic!("{name} {n}: sncircuit {ours:?}, ngspice {theirs:?}");
            };
            // Currents (`i…`) within 2e-5 A, voltages (`v…`) within 2e-3 V.
            let tol = if n.starts_with('v') { 2e-3 } else { 2e-5 };
            assert!(
                (a - b).abs() < tol,
                "{name} {n}: sncircuit {a:e}, ngspice {b:e}"
            );
        }
    }
}
