//! `.meas tran` on the accepted time points (as ngspice evaluates it), not
//! on the `.tran` output grid: with `.tran 1m …` and a 0.1 ms time constant
//! the grid misses the peak and the crossings entirely, the accepted steps
//! do not. Checked against closed forms and, when installed, ngspice.
//!
//! Tolerances: each step's local error is held below trtol·(reltol·|y| +
//! vntol) = 7·(1e-3·|y| + 1e-6) V (the defaults), ~7e-3 V at 1 V; a
//! crossing where v̇ = 5000 V/s then moves by up to 7e-3/5000 = 1.4 µs.

mod common;
mod meas_common;

use common::*;
use meas_common::*;
use std::path::Path;

/// A 0.3 ms pulse (1 µs edges) into R = 1 kΩ, C = 0.1 µF (τ = 0.1 ms),
/// sampled every 1 ms: the grid sees 0 V, ~6 mV and ~0 V.
const PULSE: &str = "fast pulse\nVin in 0 PULSE(0 1 0.2m 1u 1u 0.3m 10m)\nCin in 0 1n\n\
                     R1 in out 1k\nC1 out 0 0.1u\n.tran 1m 2m\n\
                     .meas tran vmax max v(out)\n.meas tran tup when v(out)=0.5 rise=1\n\
                     .meas tran tdn when v(out)=0.5 fall=1\n.meas tran imin min i(vin)\n\
                     .meas tran iat find i(vin) at=0.3m\n.end\n";

/// RC charging (τ = 1 ms) sampled every 1 ms: v = 1/2 at τ·ln 2 = 0.693 ms,
/// where the grid's chord from 0 to 1 − 1/e puts it at 0.791 ms.
const RC: &str = "rc\nVin in 0 1\nR1 in out 1k\nC1 out 0 1u\n.ic v(out)=0\n.tran 1m 10m\n\
                  .meas tran t50 when v(out)=0.5 rise=1\n.end\n";

/// The response of an RC (time constant `tau`) starting at 0 V to the
/// piecewise-linear input through `corners` (t, u), at time `t`: on each
/// segment u = u0 + b·(t − t0), v = u − bτ + (v0 − u0 + bτ)·e^(−(t−t0)/τ).
fn rc_response(corners: &[(f64, f64)], tau: f64, t: f64) -> f64 {
    let mut v = 0.0;
    for w in corners.windows(2) {
        let ((t0, u0), (t1, u1)) = (w[0], w[1]);
        if t <= t0 {
            break;
        }
        let b = (u1 - u0) / (t1 - t0);
        let end = t.min(t1);
        v = u0 + b * (end - t0) - b * tau + (v - u0 + b * tau) * (-(end - t0) / tau).exp();
    }
    v
}

const CORNERS: [(f64, f64); 6] = [
    (0.0, 0.0),
    (0.2e-3, 0.0),
    (0.201e-3, 1.0),
    (0.501e-3, 1.0),
    (0.502e-3, 0.0),
    (2e-3, 0.0),
];

fn closed(t: f64) -> f64 {
    rc_response(&CORNERS, 1e-4, t)
}

/// The time in (a, b) where the closed form crosses `val` (bisection).
fn crossing(mut a: f64, mut b: f64, val: f64) -> f64 {
    let up = closed(b) > closed(a);
    for _ in 0..100 {
        let m = 0.5 * (a + b);
        if (closed(m) < val) == up {
            a = m;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

fn get(m: &[(String, f64)], name: &str) -> f64 {
    m.iter()
        .find(|x| x.0 == name)
        .unwrap_or_else(|| panic!("no `{name}` in {m:?}"))
        .1
}

fn ours(dir: &Path, name: &str, text: &str) -> (Vec<(String, f64)>, Csv) {
    let deck = dir.join(name);
    std::fs::write(&deck, text).unwrap();
    let csv = dir.join(format!("{name}.csv"));
    let r = run_in(dir, &["-q", "tran", s(&deck), "-o", s(&csv)]);
    r.ok();
    (measures(&r.stderr), Csv::read(&csv))
}

/// The pulse response's peak (1 − 0.995·e^(−3) ≈ 0.9505 V at the top's
/// end) within 1e-2 V (the per-step allowance, 7e-3 V, with margin),
/// where the grid's largest sample is below 0.01 V; both 0.5 V crossings
/// within 3 µs (twice the 1.4 µs above); the current's extreme during the
/// rising edge, −(Cin·10⁶ V/s + (1 − v)/R) = −1.995 mA, within 1e-5 A; and
/// `find i(vin) at=0.3m`, −(1 − v(0.3 ms))/R, within 1e-5 A.
#[test]
fn pulse_measures_use_the_accepted_steps() {
    let dir = tempfile::tempdir().unwrap();
    let (m, csv) = ours(dir.path(), "pulse.cir", PULSE);
    let grid_max = csv.column("V(out)").iter().cloned().fold(0.0, f64::max);
    assert!(grid_max < 0.01, "{grid_max}");
    let peak = closed(0.501e-3);
    assert!((get(&m, "vmax") - peak).abs() < 1e-2, "{m:?} vs {peak}");
    let tup = crossing(0.201e-3, 0.501e-3, 0.5);
    let tdn = crossing(0.502e-3, 1e-3, 0.5);
    assert!((get(&m, "tup") - tup).abs() < 3e-6, "{m:?} vs {tup}");
    assert!((get(&m, "tdn") - tdn).abs() < 3e-6, "{m:?} vs {tdn}");
    let imin = -(1e-9 * 1e6 + (1.0 - closed(0.201e-3)) / 1e3);
    assert!((get(&m, "imin") - imin).abs() < 1e-5, "{m:?} vs {imin}");
    let iat = -(1.0 - closed(0.3e-3)) / 1e3;
    assert!((get(&m, "iat") - iat).abs() < 1e-5, "{m:?} vs {iat}");
}

/// `when v(out)=0.5` on RC charging sampled every τ: τ·ln 2 within 1.4e-5 s
/// (the allowance 7e-3 V over v̇ = 500 V/s there), while the grid's chord
/// gives 0.791 ms.
#[test]
fn a_crossing_between_grid_points_is_found_on_the_steps() {
    let dir = tempfile::tempdir().unwrap();
    let (m, csv) = ours(dir.path(), "rc.cir", RC);
    let exact = 1e-3 * 2f64.ln();
    assert!((get(&m, "t50") - exact).abs() < 1.4e-5, "{m:?} vs {exact}");
    let v = csv.column("V(out)");
    let chord = 1e-3 * 0.5 / v[1];
    assert!((chord - exact).abs() > 9e-5, "{chord}");
}

/// The pulse deck's measures through ngspice (its exported deck with the
/// `.meas` cards put back): values within 1.5e-2 (each within 7e-3 of the
/// closed form), crossings within 3 µs, currents within 2e-5 A.
#[test]
fn step_measures_agree_with_ngspice() {
    if !ngspice_available() {
        println!("SKIPPED: ngspice not found on PATH (install ngspice to cross-check .meas)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (us, _) = ours(dir.path(), "pulse.cir", PULSE);
    let them = ngspice_measures(dir.path(), &dir.path().join("pulse.cir"), PULSE);
    for (name, tol) in [
        ("vmax", 1.5e-2),
        ("tup", 3e-6),
        ("tdn", 3e-6),
        ("imin", 2e-5),
        ("iat", 2e-5),
    ] {
        let (a, b) = (get(&us, name), get(&them, name));
        assert!(
            (a - b).abs() < tol,
            "{name}: sncircuit {a:e}, ngspice {b:e}"
        );
    }
}
