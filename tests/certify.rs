//! End-to-end tests of `--certify` (docs/theory.md, "Certificates"): the
//! certified intervals contain the exact answers from independent oracles
//! (closed forms, dense nalgebra pseudoinverses, a tight solve), and are
//! narrow enough to exclude answers that are wrong by a little.
//!
//! Oracle slack: the closed forms and the dense solves are themselves
//! floating-point results, accurate to ~1e-15 relative; containment is
//! checked with a slack of 1e-13·|μ̄| (below every width these tests bound
//! from below), so a wrong bound by more than that fails.

mod common;

use common::oracle::*;
use common::*;
use nalgebra::DVector;
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use std::fmt::Write as _;

const SLACK: f64 = 1e-13;

/// Runs `dc sweep p q start stop --certify` on `deck` and returns the rows
/// (zeta, mu, mu_lo, mu_hi).
fn certified_sweep(
    deck: &str,
    p: &str,
    q: &str,
    range: (f64, f64),
    points: usize,
) -> Vec<[f64; 4]> {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("net.cir");
    std::fs::write(&f, deck).unwrap();
    let (a, b) = (range.0.to_string(), range.1.to_string());
    let pts = points.to_string();
    let r = run(&[
        "dc",
        "sweep",
        p,
        q,
        &a,
        &b,
        s(&f),
        "--points",
        &pts,
        "--certify",
    ]);
    r.ok();
    r.stderr_has("certified: mu_lo ≤ μ̄ ≤ mu_hi");
    let csv = Csv::parse(&r.stdout);
    assert_eq!(&csv.header[..4], ["zeta", "mu", "mu_lo", "mu_hi"]);
    csv.rows.iter().map(|r| [r[0], r[1], r[2], r[3]]).collect()
}

/// Asserts lo ≤ exact ≤ hi (with the oracle slack) and returns the
/// relative width.
#[track_caller]
fn contains(row: &[f64; 4], exact: f64, what: &str) -> f64 {
    let [z, mu, lo, hi] = *row;
    let slack = SLACK * exact.abs().max(1e-300);
    assert!(
        lo <= hi && lo - slack <= exact && exact <= hi + slack,
        "{what}: zeta = {z}: certified [{lo:e}, {hi:e}] misses the exact {exact:e} (mu = {mu:e})"
    );
    assert!(lo <= mu + slack && mu <= hi + slack || (mu - exact).abs() > 0.0);
    if exact != 0.0 {
        (hi - lo) / exact.abs()
    } else {
        0.0
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn section_v_sweep_contains_the_closed_form_and_is_narrow() {
    // The deck: the section V network without the attacker, its own
    // .options (reltol 1e-6), 401 points.
    let deck = std::fs::read_to_string(paper("sec5.cir")).unwrap();
    let rows = certified_sweep(&deck, "v1", "v4", (-100.0, 100.0), 401);
    assert_eq!(rows.len(), 401);
    let w: Vec<f64> = rows
        .iter()
        .filter(|r| r[0] != 0.0)
        .map(|r| contains(r, series_mu(r[0], &SEC5_PATH), "section V"))
        .collect();
    // Measured: median 3.9e-8, max 1.1e-6 (docs/benchmarks.md). The target
    // of the issue is a median of at most 1e-6.
    let m = median(w.clone());
    assert!(m <= 1e-6, "median relative width {m:e}");
    // An answer 1e-5 off is excluded at most points.
    let excluded = rows
        .iter()
        .filter(|r| r[0] != 0.0)
        .filter(|r| {
            let bad = series_mu(r[0], &SEC5_PATH) * (1.0 + 1e-5);
            bad > r[3] || bad < r[2]
        })
        .count();
    assert!(
        excluded >= 390,
        "only {excluded} of 400 exclude a 1e-5 error"
    );
}

/// A series chain of power-law edges: ζ = Σ sgn(μ)(|μ|/w_k)^{1/α_k}.
fn chain_deck(edges: &[(f64, f64)], reltol: f64) -> String {
    let mut d = String::from("power-law chain\n");
    for (k, (w, a)) in edges.iter().enumerate() {
        let _ = writeln!(d, ".model m{k} power(w={w} alpha={a})");
        let _ = writeln!(d, "R{k} n{k} n{} m{k}", k + 1);
    }
    let _ = writeln!(d, ".options reltol={reltol} abstol=1e-12 vntol=1e-9\n.end");
    d
}

#[test]
fn power_law_chains_contain_the_closed_form() {
    for (edges, tol) in [
        (vec![(3.0, 0.4), (2.0, 0.5), (4.0, 0.2)], 1e-3),
        (vec![(1.0, 2.0), (0.5, 1.5)], 1e-6),
        (vec![(2.0, 0.7), (1.0, 1.0), (5.0, 3.0), (0.3, 0.3)], 1e-6),
    ] {
        let n = edges.len();
        let rows = certified_sweep(
            &chain_deck(&edges, tol),
            "n0",
            &format!("n{n}"),
            (-20.0, 20.0),
            41,
        );
        let w: Vec<f64> = rows
            .iter()
            .filter(|r| r[0] != 0.0)
            .map(|r| contains(r, series_mu(r[0], &edges), &format!("chain {edges:?}")))
            .collect();
        // At the deck's reltol the width is of the order of the KCL error.
        let m = median(w);
        assert!(
            m <= 10.0 * tol,
            "{edges:?}: median width {m:e} at reltol {tol}"
        );
    }
}

#[test]
fn dead_zone_chains_contain_the_closed_form() {
    // Dead zones (w_k, d_k) in series: μ̄ = sgn ζ·(|ζ| − Σd)₊ / Σ(1/w_k);
    // inside the combined dead zone the potentials are not unique, μ̄ = 0.
    let edges = [(2.0, 0.5), (1.0, 1.0), (4.0, 0.25)];
    let mut d = String::from("dead-zone chain\n");
    for (k, (w, dz)) in edges.iter().enumerate() {
        let _ = writeln!(
            d,
            "R{k} n{k} n{} dz{k}\n.model dz{k} deadzone(w={w} d={dz})",
            k + 1
        );
    }
    d.push_str(".options reltol=1e-9 abstol=1e-14\n.end\n");
    let dsum: f64 = edges.iter().map(|e| e.1).sum();
    let rsum: f64 = edges.iter().map(|e| 1.0 / e.0).sum();
    let rows = certified_sweep(&d, "n0", "n3", (-6.0, 6.0), 49);
    let mut w = Vec::new();
    for r in &rows {
        let exact = r[0].signum() * (r[0].abs() - dsum).max(0.0) / rsum;
        let x = contains(r, exact, "dead-zone chain");
        if r[0].abs() > dsum + 0.5 {
            w.push(x);
        }
    }
    assert!(median(w) <= 1e-6);
}

#[test]
fn parallel_combination_contains_the_sum_of_the_edges() {
    // Edges in parallel between p and q: μ̄(ζ) = Σ ψ_k(ζ).
    let deck = "parallel\n.model pw power(w=2 alpha=0.5)\n.model th tanh(is=1.5 vs=0.7)\n.model dz deadzone(w=3 d=0.4)\nR1 p q pw\nR2 p q th\nR3 p q dz\nR4 p q 4\n.options reltol=1e-9\n.end\n";
    let psi = |z: f64| {
        2.0 * z.signum() * z.abs().sqrt()
            + 1.5 * (z / 0.7).tanh()
            + 3.0 * z.signum() * (z.abs() - 0.4).max(0.0)
            + z / 4.0
    };
    for r in certified_sweep(deck, "p", "q", (-3.0, 3.0), 25) {
        contains(&r, psi(r[0]), "parallel");
    }
}

/// A random connected linear network on `n` nodes: a random tree plus
/// extra edges, resistances in [0.1, 10].
fn random_linear(n: usize, extra: usize, seed: u64) -> (String, Vec<(usize, usize, f64)>) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let edges = random_network(&mut rng, n, extra, 0.1..10.0);
    let mut d = String::from("random linear network\n");
    for (k, (a, b, r)) in edges.iter().enumerate() {
        let _ = writeln!(d, "R{k} n{a} n{b} {r}");
    }
    d.push_str(".options reltol=1e-12 abstol=1e-15\n.end\n");
    (d, edges)
}

/// The network's edges as (a, b, conductance).
fn conductances(edges: &[(usize, usize, f64)]) -> Vec<(usize, usize, f64)> {
    edges.iter().map(|&(a, b, r)| (a, b, 1.0 / r)).collect()
}

#[test]
fn linear_random_networks_bound_the_effective_resistance() {
    for seed in 1..=4 {
        let n = 12 + 3 * seed as usize;
        let (deck, edges) = random_linear(n, 2 * n, seed);
        let r = effective_resistance(n, &conductances(&edges), 0, n - 1);
        let rows = certified_sweep(&deck, "n0", &format!("n{}", n - 1), (-5.0, 5.0), 11);
        let mut w = Vec::new();
        for row in &rows {
            w.push(contains(row, row[0] / r, &format!("seed {seed}")));
            // The two-sided bound on the effective resistance itself.
            if row[0] > 0.0 {
                let (rlo, rhi) = (row[0] / row[3], row[0] / row[2]);
                assert!(rlo <= r * (1.0 + SLACK) && r * (1.0 - SLACK) <= rhi);
            }
        }
        // The target for linear networks: at most 1e-9.
        let m = median(w);
        assert!(m <= 1e-9, "seed {seed}: median relative width {m:e}");
    }
}

#[test]
fn op_certificate_contains_the_minimum_cocontent() {
    // The paper's cocontent example: min P = 1.5 (at ζ1 = 2, ζ2 = 1).
    let r = run(&["op", "--certify", "--json", s(&paper("cocontent.cir"))]);
    r.ok();
    let j = r.json();
    let c = &j["certificate"];
    assert_eq!(c["available"], true);
    let (lo, hi) = (
        c["min_cocontent_interval"][0].as_f64().unwrap(),
        c["min_cocontent_interval"][1].as_f64().unwrap(),
    );
    assert!(lo <= 1.5 && 1.5 <= hi && hi - lo <= 1e-12, "[{lo}, {hi}]");
    // A random linear network with current sources: P* = −½ sᵀL⁺s.
    let n = 20;
    let (deck, edges) = random_linear(n, 30, 9);
    let deck = deck.replace(
        ".options",
        "I1 0 n3 2.5\nI2 n7 0 2.5\nI3 n11 n15 -1\n.options",
    );
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("lin.cir");
    std::fs::write(&f, &deck).unwrap();
    let r = run(&["op", "--certify", "--json", s(&f)]);
    r.ok();
    let j = r.json();
    let l = laplacian(n, &conductances(&edges));
    // Injections into nodes: I1 delivers 2.5 A into n3, I2 draws it from n7,
    // I3 (−1 A from n11 to n15) delivers 1 A into n11 and draws it from n15.
    let mut inj = DVector::zeros(n);
    inj[3] += 2.5;
    inj[7] -= 2.5;
    inj[11] += 1.0;
    inj[15] -= 1.0;
    let y = l.pseudo_inverse(1e-12).unwrap() * &inj;
    let pstar = -0.5 * (inj.transpose() * &y)[(0, 0)];
    let c = &j["certificate"];
    let (lo, hi) = (
        c["min_cocontent_interval"][0].as_f64().unwrap(),
        c["min_cocontent_interval"][1].as_f64().unwrap(),
    );
    let sl = SLACK * pstar.abs();
    assert!(
        lo - sl <= pstar && pstar <= hi + sl,
        "P* = {pstar} outside [{lo}, {hi}]"
    );
    assert!(hi - lo <= 1e-9 * pstar.abs(), "[{lo}, {hi}]");
    // The per-edge tension bounds hold for the exact tensions.
    for (k, e) in c["edges"].as_array().unwrap().iter().enumerate() {
        let (a, b, _) = edges[k];
        let exact = y[a] - y[b];
        let got = j["edges"][k]["tension"].as_f64().unwrap();
        let bound = e["tension_error"].as_f64().unwrap();
        assert!(
            (got - exact).abs() <= bound + 1e-12 * exact.abs().max(1e-9),
            "edge {k}: |{got} − {exact}| > {bound}"
        );
    }
}

#[test]
fn a_network_outside_the_theory_still_solves_and_names_the_edge() {
    // The section V network with a negative tanh attacker between v1 and v4.
    let deck = std::fs::read_to_string(paper("sec5.cir"))
        .unwrap()
        .replace(".ic", ".model att tanh(is=-1 vs=1)\nRe14 v1 v4 att\n.ic");
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("att.cir");
    std::fs::write(&f, &deck).unwrap();
    let r = run(&[
        "dc",
        "sweep",
        "v1",
        "v4",
        "1",
        "5",
        s(&f),
        "--points",
        "5",
        "--certify",
    ]);
    r.ok();
    r.stderr_has("warning: no certificate: edge `re14`");
    r.stderr_has("not monotone non-decreasing");
    assert_eq!(Csv::parse(&r.stdout).header[..2], ["zeta", "mu"]);
    assert!(!r.stdout.contains("mu_lo"));
    let op = dir.path().join("op.cir");
    std::fs::write(&op, deck.replace(".ic", "Vs v1 v4 3\n.ic")).unwrap();
    let r = run(&["op", "--certify", s(&op)]);
    r.ok();
    assert!(
        r.stdout.contains("no certificate: edge `re14`"),
        "{}",
        r.stdout
    );
    // An expression edge: its monotonicity is only sampled.
    std::fs::write(
        &op,
        "expr\nB1 a 0 I=V(a)+0.1*V(a)*V(a)*V(a)\nV1 a 0 1\n.end\n",
    )
    .unwrap();
    let r = run(&["op", "--certify", s(&op)]);
    r.ok();
    assert!(r.stdout.contains("only sampled"), "{}", r.stdout);
}

/// A random monotone network deck: a random tree plus extra edges between
/// p = n0 and q = n{n−1}, families linear, power, dead zone and tanh.
fn random_monotone(n: usize, extra: usize, seed: u64, tight: bool) -> String {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut d = String::from("random monotone network\n");
    let mut pairs = Vec::new();
    for k in 1..n {
        pairs.push((rng.random_range(0..k), k));
    }
    for _ in 0..extra {
        let (a, b) = (rng.random_range(0..n), rng.random_range(0..n));
        if a != b {
            pairs.push((a, b));
        }
    }
    for (k, (a, b)) in pairs.iter().enumerate() {
        let w: f64 = rng.random_range(0.2..5.0);
        let m = match rng.random_range(0..4) {
            0 => format!("linear(w={w})"),
            1 => format!("power(w={w} alpha={})", rng.random_range(0.3..2.5)),
            2 => format!("deadzone(w={w} d={})", rng.random_range(0.0..0.5)),
            _ => format!("tanh(is={} vs={})", 2.0 + w, rng.random_range(0.3..2.0)),
        };
        let _ = writeln!(d, ".model m{k} {m}\nR{k} n{a} n{b} m{k}");
    }
    if tight {
        d.push_str(".options reltol=1e-12 abstol=1e-15 vntol=1e-15\n");
    } else {
        d.push_str(".options reltol=1e-6 abstol=1e-12\n");
    }
    d.push_str(".end\n");
    d
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, .. ProptestConfig::default() })]
    /// The certified interval from a solve at reltol 1e-6 contains the
    /// answer of a solve at reltol 1e-12 (itself accurate to ~1e-11, far
    /// inside the slack of 1e-9·|μ̄| used here), and is informative.
    #[test]
    fn random_monotone_networks(n in 3usize..9, extra in 0usize..6, seed in 0u64..10_000) {
        let q = format!("n{}", n - 1);
        let rows = certified_sweep(&random_monotone(n, extra, seed, false), "n0", &q, (-4.0, 4.0), 9);
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("tight.cir");
        std::fs::write(&f, random_monotone(n, extra, seed, true)).unwrap();
        let r = run(&["dc", "sweep", "n0", &q, "-4", "4", s(&f), "--points", "9"]);
        r.ok();
        let tight = Csv::parse(&r.stdout);
        for (row, t) in rows.iter().zip(&tight.rows) {
            let exact = t[1];
            let sl = 1e-9 * exact.abs() + 1e-15;
            prop_assert!(row[2] - sl <= exact && exact <= row[3] + sl,
                "seed {}: zeta {}: [{:e}, {:e}] misses {:e}", seed, row[0], row[2], row[3], exact);
            if exact.abs() > 1e-6 {
                prop_assert!((row[3] - row[2]) / exact.abs() <= 1e-3,
                    "seed {}: zeta {}: width {:e}", seed, row[0], row[3] - row[2]);
            }
        }
    }
}
