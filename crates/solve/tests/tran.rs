//! Transient engine against independent oracles: matrix exponentials,
//! closed-form finite-time consensus, exponential divergence, charge
//! conservation, and the paper's examples.

mod common;

use common::circuit;
use common::oracle::{laplacian, random_network};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sncircuit_model::Circuit;
use sncircuit_solve::tran::{transient, Stop, TranResult, TranSpec};

fn run(c: &Circuit, tstop: f64, tstep: f64, y0: Vec<f64>) -> TranResult {
    let spec = TranSpec {
        tstart: 0.0,
        tstop,
        tstep,
        tmax: None,
        initial: y0,
        record: (0..c.nodes.len()).collect(),
        every_step: false,
        steady: None,
    };
    transient(c, &spec, Default::default()).unwrap()
}

/// Random connected linear RC network with random capacitances; returns the
/// netlist text (without .options), edges and capacitances.
fn random_rc(n: usize, seed: u64) -> (String, Vec<(usize, usize, f64)>, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let edges = random_network(&mut rng, n, n / 2, 0.2..2.0);
    let caps: Vec<f64> = (0..n).map(|_| rng.random_range(0.5..3.0)).collect();
    let mut text = String::from("random rc\n");
    for (k, (a, b, w)) in edges.iter().enumerate() {
        text.push_str(&format!("R{k} n{a} n{b} {}\n", 1.0 / w));
    }
    for (i, c) in caps.iter().enumerate() {
        text.push_str(&format!("C{i} n{i} 0 {c}\n"));
    }
    (text, edges, caps)
}

/// y(t) = C^{-1/2} V e^{-Λt} Vᵀ C^{1/2} y0 with C^{-1/2} L C^{-1/2} = V Λ Vᵀ
/// (nalgebra symmetric eigendecomposition).
fn exact_rc(edges: &[(usize, usize, f64)], caps: &[f64], y0: &[f64], t: f64) -> Vec<f64> {
    let n = caps.len();
    let s: Vec<f64> = caps.iter().map(|c| 1.0 / c.sqrt()).collect();
    let mut m = laplacian(n, edges);
    for i in 0..n {
        for j in 0..n {
            m[(i, j)] *= s[i] * s[j];
        }
    }
    let eig = nalgebra::SymmetricEigen::new(m);
    let z0 = nalgebra::DVector::from_iterator(n, (0..n).map(|i| y0[i] / s[i]));
    let coef = eig.eigenvectors.transpose() * z0;
    let decayed = nalgebra::DVector::from_iterator(
        n,
        (0..n).map(|k| coef[k] * (-eig.eigenvalues[k] * t).exp()),
    );
    let z = &eig.eigenvectors * decayed;
    (0..n).map(|i| z[i] * s[i]).collect()
}

fn max_rel_err(
    c: &Circuit,
    r: &TranResult,
    edges: &[(usize, usize, f64)],
    caps: &[f64],
    y0: &[f64],
) -> f64 {
    let _ = c;
    let mut worst: f64 = 0.0;
    let scale = y0.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    for (t, row) in r.times.iter().zip(&r.rows) {
        let ex = exact_rc(edges, caps, y0, *t);
        for (a, b) in row.iter().zip(&ex) {
            worst = worst.max((a - b).abs() / scale);
        }
    }
    worst
}

#[test]
fn linear_rc_matches_matrix_exponential_and_converges_with_reltol() {
    // Relative error (to max|y0|) ≤ 1e-6 at reltol 1e-9, and the error falls
    // as reltol falls (the controller is tolerance-proportional; BDF2 is
    // second order, so two decades of reltol buy more than one decade here).
    for &(n, seed) in &[(10usize, 1u64), (60, 2), (200, 3)] {
        let (text, edges, caps) = random_rc(n, seed);
        let mut rng = ChaCha8Rng::seed_from_u64(seed + 100);
        let y0: Vec<f64> = (0..n).map(|_| rng.random_range(-10.0..10.0)).collect();
        let mut errs = Vec::new();
        for reltol in [1e-5, 1e-7, 1e-9] {
            let c = circuit(&format!(
                "{text}.options reltol={reltol} vntol={}\n",
                reltol * 1e-3
            ));
            let r = run(&c, 5.0, 0.5, y0.clone());
            assert_eq!(r.stop, Stop::Completed);
            errs.push(max_rel_err(&c, &r, &edges, &caps, &y0));
        }
        assert!(errs[2] <= 1e-6, "n={n}: error {:e} at reltol 1e-9", errs[2]);
        assert!(
            errs[1] < errs[0] / 10.0 && errs[2] < errs[1] / 10.0,
            "n={n}: errors {errs:?} do not shrink with reltol"
        );
    }
}

#[test]
fn finite_time_consensus_of_two_nodes() {
    // ζ̇ = −2w·sgn(ζ)|ζ|^α: |ζ(t)|^{1−α} = |ζ0|^{1−α} − 2w(1−α)t until the
    // settling time T = |ζ0|^{1−α}/(2w(1−α)), then ζ ≡ 0.
    for &(w, alpha, z0) in &[(1.0f64, 0.5f64, 2.0f64), (3.0, 0.2, 5.0), (0.5, 0.8, -3.0)] {
        let c = circuit(&format!(
            ".\n.model f power(w={w} alpha={alpha})\nR1 a b f\n.options reltol=1e-10 vntol=1e-13\n"
        ));
        let tset = z0.abs().powf(1.0 - alpha) / (2.0 * w * (1.0 - alpha));
        let spec = TranSpec {
            tstart: 0.0,
            tstop: 2.0 * tset,
            tstep: tset / 40.0,
            tmax: None,
            initial: vec![z0 / 2.0, -z0 / 2.0],
            record: vec![0, 1],
            every_step: true,
            steady: None,
        };
        let r = transient(&c, &spec, Default::default()).unwrap();
        let exact = |t: f64| -> f64 {
            let base = z0.abs().powf(1.0 - alpha) - 2.0 * w * (1.0 - alpha) * t;
            z0.signum()
                * if base > 0.0 {
                    base.powf(1.0 / (1.0 - alpha))
                } else {
                    0.0
                }
        };
        // Trajectory: within 1e-6·|ζ0| at every accepted step. (The step
        // controller bounds the error per step, so the global error scales
        // like reltol^(2/3); reltol 1e-10 gives ~2e-7·|ζ0| here.)
        for (t, row) in r.times.iter().zip(&r.rows) {
            let z = row[0] - row[1];
            assert!(
                (z - exact(*t)).abs() <= 1e-6 * z0.abs(),
                "w={w} α={alpha} t={t}: ζ={z} exact {}",
                exact(*t)
            );
        }
        // Settling: |ζ| first drops below thr = 1e-9·|ζ0| when the closed form
        // says it does (T minus thr^{1−α}/(2w(1−α))), within 0.1 % of T, and
        // stays below it after T.
        let thr = 1e-9 * z0.abs();
        let t_thr = tset - thr.powf(1.0 - alpha) / (2.0 * w * (1.0 - alpha));
        let ts = r
            .times
            .iter()
            .zip(&r.rows)
            .find(|(_, row)| (row[0] - row[1]).abs() <= thr)
            .map(|(t, _)| *t)
            .unwrap();
        assert!(
            (ts - t_thr).abs() <= 1e-3 * tset,
            "settled at {ts}, expected {t_thr} (T = {tset})"
        );
        for (t, row) in r.times.iter().zip(&r.rows) {
            if *t > tset * 1.001 {
                assert!(
                    (row[0] - row[1]).abs() <= thr,
                    "t={t}: ζ={} after settling",
                    row[0] - row[1]
                );
            }
        }
        // And no "timestep too small": it finished.
        assert_eq!(r.stop, Stop::Completed);
    }
}

#[test]
fn negative_edge_diverges_at_the_right_time() {
    // ψ(v) = −0.5·v between two nodes: ζ̇ = +ζ, so with ζ0 = 2 and mean 0,
    // y1 = e^t crosses the 1e9 bound at t = ln 1e9.
    let c = circuit(".\nR1 a b -2\n.options reltol=1e-8 vntol=1e-9\n");
    let r = run(&c, 40.0, 0.5, vec![1.0, -1.0]);
    let Stop::Diverged { time, nodes } = &r.stop else {
        panic!("no divergence: {:?}", r.stop)
    };
    let t_exact = 1e9f64.ln();
    assert!(
        *time >= t_exact - 1e-6 && *time < t_exact + 0.5,
        "diverged at {time}, exact crossing {t_exact}"
    );
    assert_eq!(nodes.len(), 2);
    // The state at the stop time is still accurate: y1 = e^t within 1e-3
    // (relative errors of an exponentially growing solution accumulate
    // linearly over the ~10⁴ steps: about 5e-4 at reltol 1e-8).
    let y1 = r.final_potentials[0];
    assert!(
        (y1 / time.exp() - 1.0).abs() < 1e-3,
        "y1 = {y1} at t = {time}"
    );
    // Everything up to the stop was recorded.
    assert!(r.times.last().unwrap() >= &t_exact);
}

#[test]
fn charge_is_conserved_with_odd_edges() {
    // Σ C_i y_i is invariant for any edges (each current leaves one node and
    // enters another); BDF preserves it to rounding. Checked at 1e-10
    // relative on a random network of power-law, dead-zone, tanh and linear
    // edges with random capacitances.
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let n = 40;
    let mut text = String::from("mixed\n.model p power(w=1 alpha=0.5)\n.model d deadzone(w=1 d=0.5)\n.model t tanh(is=1 vs=1)\n");
    for i in 1..n {
        let j = rng.random_range(0..i);
        let fam = ["p", "d", "t"][rng.random_range(0..3)];
        text.push_str(&format!("R{i} n{j} n{i} {fam}\n"));
    }
    for k in 0..20 {
        let (a, b) = (rng.random_range(0..n), rng.random_range(0..n));
        if a != b {
            text.push_str(&format!("Rx{k} n{a} n{b} {}\n", rng.random_range(0.5..5.0)));
        }
    }
    for i in 0..n {
        text.push_str(&format!("C{i} n{i} 0 {}\n", rng.random_range(0.1..4.0)));
    }
    text.push_str(".options reltol=1e-6 vntol=1e-9\n");
    let c = circuit(&text);
    let y0: Vec<f64> = (0..n).map(|_| rng.random_range(-10.0..10.0)).collect();
    let r = run(&c, 20.0, 1.0, y0.clone());
    let q_scale: f64 = c
        .nodes
        .iter()
        .zip(&y0)
        .map(|(nd, y)| nd.capacitance * y.abs())
        .sum();
    let drift = (r.charge_final - r.charge_initial).abs() / q_scale;
    assert!(drift <= 1e-10, "charge drift {drift:e}");
}

#[test]
fn sec5_without_e14_reaches_agreement_at_the_mean() {
    // Corollary 1 (strictly positive network): agreement; single integrators
    // conserve Σ y, so the value is the mean of x(0) = 2.0.
    let c = circuit(&sncircuit_model::gen::paper_sec5());
    let y0: Vec<f64> = c.nodes.iter().map(|n| n.ic.unwrap()).collect();
    let r = run(&c, 40.0, 1.0, y0);
    let cl = sncircuit_analysis::clusters(&r.final_potentials, 1e-6);
    assert_eq!(cl.len(), 1, "{cl:?}");
    assert!((cl[0].value - 2.0).abs() < 1e-6);
}

#[test]
fn example1_agreement_and_clusters() {
    // e1 strictly positive: the tree e1..e5 spans the nodes → agreement at
    // the mean −1/3 (Corollary 2).
    let c = circuit(&sncircuit_model::gen::paper_example1(false));
    let y0: Vec<f64> = c.nodes.iter().map(|n| n.ic.unwrap()).collect();
    let r = run(&c, 80.0, 1.0, y0.clone());
    let cl = sncircuit_analysis::clusters(&r.final_potentials, 1e-6);
    assert_eq!(cl.len(), 1, "{cl:?}");
    assert!((cl[0].value + 1.0 / 3.0).abs() < 1e-6);
    // e1 a dead zone: two clusters, one per component of G_>, at a distance
    // inside the interval of the distance corollary.
    let c = circuit(&sncircuit_model::gen::paper_example1(true));
    let r = run(&c, 80.0, 1.0, y0);
    let cl = sncircuit_analysis::clusters(&r.final_potentials, 1e-6);
    assert_eq!(cl.len(), 2, "{cl:?}");
    let names = |k: usize| -> Vec<&str> {
        cl[k]
            .nodes
            .iter()
            .map(|&i| c.nodes[i].name.as_str())
            .collect()
    };
    assert_eq!(names(0), vec!["v1", "v6"]);
    assert_eq!(names(1), vec!["v2", "v3", "v4", "v5"]);
    let (v1, v2) = (c.node("v1").unwrap(), c.node("v2").unwrap());
    let (zmin, zmax) = sncircuit_analysis::distance_bounds(&c, v1, v2).unwrap();
    let d = r.final_potentials[v1] - r.final_potentials[v2];
    assert!(
        zmin <= d && d <= zmax,
        "distance {d} outside [{zmin}, {zmax}]"
    );
    // The reconstruction reproduces the paper's 0.48.
    assert!((d - 0.48).abs() < 0.005, "distance {d}");
}
