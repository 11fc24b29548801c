//! The theory as computations: edge classification (every branch), the
//! Corollary 3 bounds on graphs with known answers (and the erratum), the
//! block decomposition, every verdict kind, and analyze against simulate on
//! the bundled decks and on random small signed networks.

use sncircuit_analysis::bounds::{corollary3, printed_bounds};
use sncircuit_analysis::edge::{classify, Method, SignClass, ZeroPiece};
use sncircuit_analysis::simulate::{simulate, Outcome, SimConfig};
use sncircuit_analysis::{analyze, Config, VerdictKind};
use sncircuit_model::Circuit;

fn circuit(text: &str) -> Circuit {
    let p = sncircuit_netlist::parse_str("t.cir", text, None);
    let e = sncircuit_model::elaborate(&p);
    assert!(!e.has_errors(), "{:?}", e.diagnostics);
    e.circuit.unwrap()
}

fn paper(name: &str) -> Circuit {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../netlists/paper")
        .join(name);
    let (p, e) = sncircuit_model::load(&path);
    assert!(!e.has_errors(), "{name}: {:?}", e.diagnostics);
    let _ = p;
    e.circuit.unwrap()
}

/// One edge `R1 a b MODEL` (or a B source line) classified on [−n, n].
fn edge(card: &str, n: f64) -> sncircuit_analysis::edge::EdgeReport {
    let c = circuit(&format!("t\n{card}\n"));
    classify(&c, 0, n)
}

// ---------------------------------------------------------------------------
// classification

#[test]
fn linear_edges_and_their_sign_flip() {
    // ψ = 2ζ: ISP with ε = w = 2 exactly (ζψ = 2ζ²), on any range.
    let e = edge("R1 a b 0.5", 10.0);
    assert_eq!(e.sign, SignClass::StrictlyPositive);
    assert_eq!(e.passivity.epsilon_on_range, 2.0);
    assert!(e.passivity.input_strictly_passive);
    assert_eq!(e.zeros, vec![ZeroPiece::Point { at: 0.0 }]);
    assert_eq!(e.zero_hull, Some((0.0, 0.0)));
    let e = edge(".model n linear(w=-3)\nR1 a b n", 10.0);
    assert_eq!(e.sign, SignClass::StrictlyNegative);
    assert!(e.passivity.input_strictly_active && !e.passivity.input_strictly_passive);
    assert_eq!(e.passivity.sup_ratio_on_range, -3.0);
}

#[test]
fn power_law_is_strictly_positive_but_isp_only_on_a_range() {
    // ψ/ζ = 3|ζ|^{-0.6}: its infimum on (0, 100] is 3·100^{-0.6}, and 0 globally.
    let e = edge(".model f power(w=3 alpha=0.4)\nR1 a b f", 100.0);
    assert_eq!(e.sign, SignClass::StrictlyPositive);
    assert_eq!(e.passivity.method, Method::ClosedForm);
    let want = 3.0 * 100f64.powf(-0.6);
    assert!((e.passivity.epsilon_on_range - want).abs() <= 1e-15 * want);
    assert!(e.passivity.input_strictly_passive_on_range);
    assert!(!e.passivity.input_strictly_passive, "ε → 0 as |ζ| → ∞");
    assert_eq!(e.passivity.epsilon_global, 0.0);
    // α > 1: ψ/ζ → 0 at the origin, so not ISP even on a range.
    let e = edge(".model f power(w=1 alpha=2)\nR1 a b f", 100.0);
    assert_eq!(e.sign, SignClass::StrictlyPositive);
    assert_eq!(e.passivity.epsilon_on_range, 0.0);
    assert!(!e.passivity.input_strictly_passive_on_range);
    // Sign flipped: strictly negative, active on the range.
    let e = edge(".model f power(w=-2 alpha=0.5)\nR1 a b f", 4.0);
    assert_eq!(e.sign, SignClass::StrictlyNegative);
    assert!(e.passivity.input_strictly_active_on_range);
    assert!(
        (e.passivity.sup_ratio_on_range + 1.0).abs() < 1e-15,
        "−2·4^(−1/2)"
    );
}

#[test]
fn dead_zone_is_positive_not_strictly_with_a_nonzero_equilibrium() {
    let e = edge(".model dz deadzone(w=1 d=1)\nR1 a b dz", 100.0);
    assert_eq!(e.sign, SignClass::Positive);
    assert_eq!(e.zeros, vec![ZeroPiece::Interval { lo: -1.0, hi: 1.0 }]);
    assert_eq!(e.zero_hull, Some((-1.0, 1.0)));
    assert_eq!(e.witnesses.len(), 1);
    let w = e.witnesses[0];
    assert!(w.tension != 0.0 && w.flow == 0.0, "{w:?}");
    assert_eq!(e.passivity.epsilon_on_range, 0.0);
    // ψ/ζ = 1 − 1/|ζ| at |ζ| = 100.
    assert!((e.passivity.sup_ratio_on_range - 0.99).abs() < 1e-15);
    let e = edge(".model dz deadzone(w=-1 d=1)\nR1 a b dz", 100.0);
    assert_eq!(e.sign, SignClass::Negative);
    assert_eq!(e.witnesses[0].flow, 0.0);
}

#[test]
fn chua_diode_active_and_tanh_positive() {
    let e = edge(".model ch chua(ga=-2 gb=-0.5 bp=1)\nR1 a b ch", 10.0);
    assert_eq!(e.sign, SignClass::StrictlyNegative);
    // ψ/ζ between ga = −2 and gb + (ga − gb)·bp/N = −0.5 − 1.5/10 = −0.65.
    assert!((e.passivity.sup_ratio_on_range + 0.65).abs() < 1e-15);
    assert_eq!(e.passivity.epsilon_on_range, -2.0);
    let e = edge(".model t tanh(is=2 vs=1)\nR1 a b t", 5.0);
    assert_eq!(e.sign, SignClass::StrictlyPositive);
    let want = 2.0 * 5f64.tanh() / 5.0;
    assert!((e.passivity.epsilon_on_range - want).abs() < 1e-15);
    assert!(!e.passivity.input_strictly_passive, "tanh saturates");
}

#[test]
fn josephson_is_neither_with_two_witnesses_and_a_zero_lattice() {
    let e = edge(".model j josephson(ic=1 phi=1)\nR1 a b j", 10.0);
    assert_eq!(e.sign, SignClass::Neither);
    assert_eq!(e.witnesses.len(), 2);
    let (p, n) = (e.witnesses[0], e.witnesses[1]);
    // The witnesses are real: ζψ(ζ) has opposite signs there.
    assert!(
        p.tension * p.flow > 0.0 && n.tension * n.flow < 0.0,
        "{e:?}"
    );
    // Zeros kπ for |kπ| ≤ 10: k = −3..3.
    assert_eq!(e.zeros.len(), 7, "{:?}", e.zeros);
    assert!(e.zero_hull.is_none(), "periodic zeros are unbounded");
}

#[test]
fn expression_edges_are_sampled_and_their_roots_bracketed() {
    // ψ = ζ(ζ² − 4): zeros at −2, 0, 2 found by bracketing; neither sign.
    let e = edge("B1 a b I={V(a,b)*(V(a,b)*V(a,b)-4)}", 10.0);
    assert_eq!(e.sign_method, Method::Sampled);
    assert_eq!(e.zeros_method, Method::Sampled);
    assert_eq!(e.sign, SignClass::Neither);
    let pts: Vec<f64> = e.zeros.iter().map(|z| z.lo()).collect();
    assert_eq!(pts.len(), 3, "{:?}", e.zeros);
    for (got, want) in pts.iter().zip([-2.0, 0.0, 2.0]) {
        assert!((got - want).abs() < 1e-12, "{pts:?}");
    }
    let (p, n) = (e.witnesses[0], e.witnesses[1]);
    assert!(p.tension * p.flow > 0.0 && n.tension * n.flow < 0.0);
    // A clipped expression: exact zero run [−1, 1] (a sampled dead zone).
    let e = edge("B1 a b I={max(V(a,b)-1,0)+min(V(a,b)+1,0)}", 10.0);
    assert_eq!(e.zeros.len(), 1);
    let z = e.zeros[0];
    assert!(
        (z.lo() + 1.0).abs() < 1e-12 && (z.hi() - 1.0).abs() < 1e-12,
        "{z:?}"
    );
}

#[test]
fn tunnel_diode_is_strictly_positive_but_not_monotone() {
    let e = edge(
        ".model td tunnel(ip=1 vp=0.1 is=1e-9 vt=0.025)\nR1 a b td",
        1.0,
    );
    assert_eq!(e.sign, SignClass::StrictlyPositive);
    assert!(!e.monotone);
    assert_eq!(e.zeros, vec![ZeroPiece::Point { at: 0.0 }]);
}

// ---------------------------------------------------------------------------
// Corollary 3 and blocks

#[test]
fn bounds_on_a_chain_of_dead_zones() {
    // a →(d=1) b →(d=2) c, and a direct linear edge a–d elsewhere.
    let c = circuit(
        "t\n.model d1 deadzone(d=1)\n.model d2 deadzone(d=2)\nR1 a b d1\nR2 b c d2\nR3 c e 1\n",
    );
    let h: Vec<_> = (0..3).map(|k| classify(&c, k, 100.0).zero_hull).collect();
    let (a, cc, e) = (
        c.node("a").unwrap(),
        c.node("c").unwrap(),
        c.node("e").unwrap(),
    );
    // y_a − y_c ∈ [−3, 3]: the sum of the two intervals.
    assert_eq!(corollary3(&c, &h, a, cc), Some((-3.0, 3.0)));
    // The linear edge adds nothing: y_c = y_e.
    assert_eq!(corollary3(&c, &h, e, cc), Some((0.0, 0.0)));
    assert_eq!(corollary3(&c, &h, cc, a), Some((-3.0, 3.0)));
}

#[test]
fn asymmetric_intervals_swap_against_the_orientation() {
    // ψ = 0 on [−1, 3] (a pwl), edge a → b: y_a − y_b ∈ [−1, 3], y_b − y_a ∈ [−3, 1].
    let c = circuit("t\n.model z pwl (-2,-1) (-1,0) (3,0) (4,1)\nR1 a b z\n");
    let h = vec![classify(&c, 0, 100.0).zero_hull];
    assert_eq!(h[0], Some((-1.0, 3.0)));
    let (a, b) = (c.node("a").unwrap(), c.node("b").unwrap());
    assert_eq!(corollary3(&c, &h, a, b), Some((-1.0, 3.0)));
    assert_eq!(corollary3(&c, &h, b, a), Some((-3.0, 1.0)));
    // The printed formula gives [−(−1), −3] = [1, −3] for (b, a): empty.
    assert_eq!(printed_bounds(&c, &h, b, a), Some((1.0, -3.0)));
}

#[test]
fn erratum_example1_pair_v2_v1() {
    let c = paper("example1-deadzone.cir");
    let h: Vec<_> = (0..c.edges.len())
        .map(|k| classify(&c, k, 100.0).zero_hull)
        .collect();
    let (v1, v2) = (c.node("v1").unwrap(), c.node("v2").unwrap());
    assert_eq!(corollary3(&c, &h, v2, v1), Some((-1.0, 1.0)));
    assert_eq!(corollary3(&c, &h, v1, v2), Some((-1.0, 1.0)));
    // The printed formula: e1 (v1 → v2) against its orientation gives [1, −1].
    let (lo, hi) = printed_bounds(&c, &h, v2, v1).unwrap();
    assert!(lo > hi, "printed formula [{lo}, {hi}] is empty");
    assert_eq!((lo, hi), (1.0, -1.0));
}

// ---------------------------------------------------------------------------
// verdicts

fn cfg() -> Config {
    Config {
        points: 201,
        ..Config::default()
    }
}

#[test]
fn verdict_agreement_for_sec5_and_f1() {
    let r = analyze(&paper("sec5.cir"), &cfg()).unwrap();
    assert_eq!(r.verdict, VerdictKind::Agreement);
    assert_eq!(r.possible_cluster_counts, vec![1]);
    // Σ x(0) / 11 = 22 / 11.
    assert_eq!(r.predicted_agreement_value, Some(2.0));
    let r = analyze(&paper("sec5-f1.cir"), &cfg()).unwrap();
    assert_eq!(r.verdict, VerdictKind::Agreement, "{}", r.reason);
    let a = &r.attackers[0];
    assert!(a.single_cycle && a.exists_by_proposition3);
    assert_eq!(a.zero_set, vec![ZeroPiece::Point { at: 0.0 }]);
    // min (F_e − tanh)/ζ at ζ = ±100 is (F_e(100) − tanh 100)/100, F_e from
    // the series closed form (μ = 9.15439 at ζ = 100; tests/common).
    assert!(
        (a.min_ratio - (9.154388780992274 - 1.0) / 100.0).abs() < 1e-6,
        "{}",
        a.min_ratio
    );
}

#[test]
fn verdict_convergence_for_f3_with_four_clusters_allowed() {
    let r = analyze(&paper("sec5-f3.cir"), &cfg()).unwrap();
    assert_eq!(r.verdict, VerdictKind::Convergence, "{}", r.reason);
    assert_eq!(r.possible_cluster_counts, vec![1, 4]);
    let a = &r.attackers[0];
    assert_eq!(a.zero_set.len(), 1);
    // The zero set on the 201-point grid (step 1) is [−9, 9].
    assert_eq!(a.zero_set[0], ZeroPiece::Interval { lo: -9.0, hi: 9.0 });
    assert!(a.sign_changes.is_empty() && a.holds_on_range);
    assert_eq!(r.predicted_agreement_value, None);
}

#[test]
fn verdict_not_guaranteed_for_f2_with_a_witness() {
    let r = analyze(&paper("sec5-f2.cir"), &cfg()).unwrap();
    assert_eq!(r.verdict, VerdictKind::NotGuaranteed);
    let w = r.witness_zeta.unwrap();
    let a = &r.attackers[0];
    // The witness is a sample where (ψ_k̂ + ψ̄)·ζ < 0, checked from the samples.
    let s = a.samples.iter().find(|s| s.zeta == w).unwrap();
    assert!((s.psi_hat + s.psi_bar) * w < 0.0);
    // F2 is an expression edge: sampled classification.
    assert_eq!(r.edges[13].sign_method, Method::Sampled);
    assert_eq!(r.edges[13].sign, SignClass::StrictlyNegative);
    // F_e + F2 < 0 on every ζ > 0: the ratio is negative everywhere.
    assert!(a.max_ratio < 0.0);
}

#[test]
fn verdict_no_verdict_names_the_hypothesis() {
    // Sources: not the paper's model.
    let r = analyze(&paper("cocontent.cir"), &cfg()).unwrap();
    assert_eq!(r.verdict, VerdictKind::NoVerdict);
    assert!(r.failed_hypothesis.as_deref().unwrap().contains("source"));
    // Two negative edges on one cycle.
    let c =
        circuit("t\n.model n linear(w=-0.1)\nR1 a b 1\nR2 b c 1\nR3 c a n\nR4 a b n\n.ic V(a)=1\n");
    let r = analyze(&c, &cfg()).unwrap();
    assert_eq!(r.verdict, VerdictKind::NoVerdict);
    let h = r.failed_hypothesis.unwrap();
    assert!(
        h.contains("common cycle") && h.contains("r3") && h.contains("r4"),
        "{h}"
    );
    // A non-monotone strictly positive edge in a signed network.
    let c = circuit(
        "t\n.model td tunnel(ip=1 vp=0.1 is=1e-9 vt=0.025)\n.model n linear(w=-0.1)\nR1 a b td\nR2 b c 1\nR3 c a n\n",
    );
    let r = analyze(&c, &cfg()).unwrap();
    assert_eq!(r.verdict, VerdictKind::NoVerdict);
    assert!(r.failed_hypothesis.unwrap().contains("monotone"));
}

#[test]
fn linear_triangle_threshold_is_one_over_r_bar() {
    // Without k̂ the terminals are joined by two unit resistors in series: r̄ = 2.
    let net = |w: f64| {
        circuit(&format!(
            "t\n.model n linear(w={w})\nR1 a b 1\nR2 b c 1\nR3 a c n\n.ic V(a)=3 V(b)=-1 V(c)=1\n"
        ))
    };
    let r = analyze(&net(-0.4), &cfg()).unwrap();
    let l = r.attackers[0].linear.as_ref().unwrap();
    assert!((l.r_bar - 2.0).abs() < 1e-12, "{}", l.r_bar);
    assert!(l.sweep_relative_deviation < 1e-9);
    assert!(
        !r.attackers[0].range_only,
        "closed form for linear networks"
    );
    assert_eq!(r.verdict, VerdictKind::Agreement);
    assert_eq!(r.predicted_agreement_value, Some(1.0));
    let r = analyze(&net(-0.6), &cfg()).unwrap();
    assert_eq!(r.verdict, VerdictKind::NotGuaranteed);
    // w = −1/r̄: (ψ_k̂ + ψ̄) ≡ 0, clusters possible, 1 or 3 (Corollary 7).
    let r = analyze(&net(-0.5), &cfg()).unwrap();
    assert_eq!(r.verdict, VerdictKind::Convergence, "{}", r.reason);
    assert_eq!(r.possible_cluster_counts, vec![1, 3]);
}

#[test]
fn a_bridge_attacker_needs_no_sweep() {
    // k̂ a dead zone hanging off a strictly positive triangle.
    let c = circuit(
        "t\n.model dz deadzone(d=1)\nR1 a b 1\nR2 b c 1\nR3 c a 1\nR4 c d dz\n.ic V(a)=1 V(d)=5\n",
    );
    let r = analyze(&c, &cfg()).unwrap();
    assert_eq!(r.verdict, VerdictKind::Convergence);
    assert_eq!(r.possible_cluster_counts, vec![1, 2]);
    assert!(r.attackers[0].psi_bar_method.contains("bridge"));
}

// ---------------------------------------------------------------------------
// analyze against simulate

fn sim() -> SimConfig {
    // The command's defaults: up to t = 10^4, steady below 1e-9 V/s.
    SimConfig::default()
}

#[test]
fn bundled_decks_simulate_as_predicted() {
    for (name, clusters) in [
        ("sec5.cir", Some(1)),
        ("sec5-f1.cir", Some(1)),
        ("sec5-f3.cir", Some(4)),
        ("example1.cir", Some(1)),
        ("example1-deadzone.cir", Some(2)),
        ("sec5-f2.cir", None),
    ] {
        let c = paper(name);
        let r = analyze(&c, &cfg()).unwrap();
        let o = simulate(&c, &r, &sim()).unwrap();
        assert!(o.consistent, "{name}: {}", o.comparison);
        match clusters {
            Some(n) => {
                assert_eq!(o.outcome, Outcome::SteadyState, "{name}");
                assert_eq!(o.clusters.len(), n, "{name}");
            }
            None => assert_eq!(o.outcome, Outcome::Diverged, "{name}"),
        }
        if name == "sec5-f3.cir" {
            // The paper: max cluster {v1, v5, v6, v7} near 6.55, min {v4, v11}
            // near −2.45, distance about 9 (the edge of the zero set).
            let top = &o.clusters[0];
            let bot = &o.clusters[3];
            assert_eq!(top.nodes, ["v1", "v5", "v6", "v7"]);
            assert_eq!(bot.nodes, ["v4", "v11"]);
            assert!((top.value - 6.55).abs() < 0.05 && (bot.value + 2.45).abs() < 0.05);
            let z = o.attacker_tensions[0].1;
            assert!((z - 9.0).abs() < 1e-4, "{z}");
        }
    }
}

/// A small random connected signed network: a random tree plus chords,
/// strictly positive linear or power-law edges, and one attacker edge k̂ of
/// random sign and strength on a cycle.
fn random_network(seed: u64) -> String {
    use rand::{RngExt, SeedableRng};
    let mut g = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let n = g.random_range(3..7usize);
    let mut s = format!("random {seed}\n");
    let mut k = 0;
    let mut card = |s: &mut String, a: usize, b: usize, g: &mut rand_chacha::ChaCha8Rng| {
        k += 1;
        if g.random_bool(0.5) {
            s.push_str(&format!("R{k} n{a} n{b} {}\n", g.random_range(0.5..2.0)));
        } else {
            s.push_str(&format!(
                ".model m{k} power(w={} alpha={})\nR{k} n{a} n{b} m{k}\n",
                g.random_range(0.5..2.0),
                g.random_range(0.5..1.5)
            ));
        }
    };
    for i in 1..n {
        let j = g.random_range(0..i);
        card(&mut s, i, j, &mut g);
    }
    for _ in 0..g.random_range(0..3) {
        let (a, b) = (g.random_range(0..n), g.random_range(0..n));
        if a != b {
            card(&mut s, a, b, &mut g);
        }
    }
    // The attacker between two distinct nodes: linear, weak to strong.
    let (a, b) = (0, n - 1);
    s.push_str(&format!(
        ".model att linear(w={})\nRk n{a} n{b} att\n",
        -g.random_range(0.05..1.5)
    ));
    s.push_str(".ic");
    for i in 0..n {
        s.push_str(&format!(" V(n{i})={}", g.random_range(-5.0..5.0)));
    }
    s.push_str("\n.options reltol=1e-6 vntol=1e-9\n");
    s
}

#[test]
fn random_small_signed_networks_simulate_as_predicted() {
    let mut kinds = std::collections::BTreeMap::new();
    for seed in 0..16 {
        let text = random_network(seed);
        let c = circuit(&text);
        let r = analyze(&c, &cfg()).unwrap();
        *kinds.entry(r.verdict.name()).or_insert(0) += 1;
        let o = simulate(&c, &r, &sim()).unwrap();
        match r.verdict {
            VerdictKind::Agreement => {
                assert_eq!(o.outcome, Outcome::SteadyState, "{text}");
                assert_eq!(o.clusters.len(), 1, "{text}");
                // Conservation: the value is the capacitance-weighted mean.
                let want = r.predicted_agreement_value.unwrap();
                assert!(
                    (o.clusters[0].value - want).abs() <= 1e-6 * (1.0 + want.abs()),
                    "{text}"
                );
            }
            VerdictKind::Convergence => {
                assert_eq!(o.outcome, Outcome::SteadyState, "{text}");
                assert!(
                    r.possible_cluster_counts.contains(&o.clusters.len()),
                    "{text}"
                );
            }
            _ => {}
        }
        assert!(
            o.consistent || o.outcome == Outcome::NotSteady,
            "{text}\n{}",
            o.comparison
        );
    }
    // Both kinds occur, so the test exercises both implications.
    assert!(
        kinds.get("agreement").copied().unwrap_or(0) >= 2,
        "{kinds:?}"
    );
    assert!(
        kinds.get("not-guaranteed").copied().unwrap_or(0) >= 2,
        "{kinds:?}"
    );
}

// ---------------------------------------------------------------------------
// the F3 table and a text snapshot

/// The section V path e1–e3 in series: ζ(μ) = Σ sgn(μ)(|μ|/w)^{1/α}, the
/// closed-form inverse of F_e.
fn series_zeta(mu: f64) -> f64 {
    [(3.0, 0.4), (2.0, 0.5), (4.0, 0.2)]
        .iter()
        .map(|&(w, a): &(f64, f64)| mu.signum() * (mu.abs() / w).powf(1.0 / a))
        .sum()
}

fn series_mu(z: f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 64.0f64);
    for _ in 0..200 {
        let m = 0.5 * (lo + hi);
        if series_zeta(m) < z.abs() {
            lo = m
        } else {
            hi = m
        }
    }
    z.signum() * 0.5 * (lo + hi)
}

/// Every point of F3's table lies on −F_e (closed form, to 1e-12 relative in
/// ζ), F3 = −F_e(9) beyond ±9, and F_e + F3 ≥ 0 with at most 4e-6 between
/// the points (the chords of a concave function; checked at 7 points per
/// segment against the bisected closed form, good to 1e-14).
#[test]
fn f3_table_is_minus_fe_on_minus9_9() {
    let c = paper("sec5-f3.cir");
    let f = c.edges[13].func.clone();
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../netlists/paper/sec5-f3.cir"),
    )
    .unwrap();
    let mut pts: Vec<(f64, f64)> = Vec::new();
    for l in text.lines().filter(|l| l.starts_with("+ (")) {
        for p in l[2..].split_whitespace() {
            let p = p.trim_start_matches('(').trim_end_matches(')');
            let (a, b) = p.split_once(',').unwrap();
            pts.push((a.parse().unwrap(), b.parse().unwrap()));
        }
    }
    assert_eq!(pts.len(), 2003);
    let fe9 = series_mu(9.0);
    for &(z, y) in &pts {
        if z.abs() <= 9.0 && z != 0.0 {
            assert!(
                (series_zeta(-y) - z).abs() <= 1e-12 * z.abs().max(1e-9),
                "({z}, {y})"
            );
        } else if z.abs() > 9.0 {
            assert!((y + fe9 * z.signum()).abs() < 1e-12);
        }
        assert_eq!(f.eval(z), y);
    }
    let mut worst = 0.0f64;
    for w in pts.windows(2) {
        for k in 1..8 {
            let z = w[0].0 + (w[1].0 - w[0].0) * k as f64 / 8.0;
            let h = (series_mu(z) + f.eval(z)) * z.signum();
            assert!(h >= -1e-12, "F_e + F3 < 0 at {z}: {h}");
            if z.abs() <= 9.0 {
                worst = worst.max(h);
            }
        }
    }
    assert!(worst <= 4e-6, "{worst}");
}

#[test]
fn snapshot_linear_triangle_at_the_threshold() {
    let c = circuit(
        "t\n.model n linear(w=-0.5)\nR1 a b 1\nR2 b c 1\nR3 a c n\n.ic V(a)=3 V(b)=-1 V(c)=1\n",
    );
    let r = analyze(&c, &cfg()).unwrap();
    insta::assert_snapshot!(sncircuit_analysis::text::render("triangle.cir", &r, None));
}

/// An attacker that passes on [−100, 100] and fails beyond: ψ = −0.05ζ
/// against F_e, which grows like 4ζ^{0.2}. F_e(100) = 9.15 > 5, but
/// F_e(500) < 4·500^{0.2} = 13.9 < 25 = 0.05·500. The probes must catch it.
#[test]
fn an_attacker_that_fails_only_beyond_the_range_is_not_guaranteed() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../netlists/paper/sec5.cir");
    let text = std::fs::read_to_string(path)
        .unwrap()
        .replace(".end", ".model weak linear(w=-0.05)\nRe14 v1 v4 weak\n.end");
    let r = analyze(&circuit(&text), &cfg()).unwrap();
    let a = &r.attackers[0];
    assert!(a.holds_on_range, "passes on the samples of [-100, 100]");
    assert_eq!(r.verdict, VerdictKind::NotGuaranteed);
    let w = r.witness_zeta.unwrap();
    assert!(w.abs() > 100.0, "{w}");
    assert!(r.reason.contains("beyond the range"), "{}", r.reason);
}

#[test]
fn printed_bounds_give_up_on_dense_graphs_instead_of_hanging() {
    let mut t = String::from("k12\n.model dz deadzone(d=1)\n");
    let mut k = 0;
    for a in 0..12 {
        for b in a + 1..12 {
            k += 1;
            t.push_str(&format!("R{k} n{a} n{b} dz\n"));
        }
    }
    let c = circuit(&t);
    let h: Vec<_> = (0..c.edges.len())
        .map(|k| classify(&c, k, 10.0).zero_hull)
        .collect();
    let start = std::time::Instant::now();
    assert_eq!(printed_bounds(&c, &h, 0, 11), None);
    assert!(start.elapsed().as_secs() < 10);
    // The shortest-path bound is immediate: the direct edge, [−1, 1].
    assert_eq!(corollary3(&c, &h, 0, 11), Some((-1.0, 1.0)));
}

#[test]
fn pair_bounds_need_a_positive_network() {
    let r = analyze(
        &paper("sec5-f3.cir"),
        &Config {
            pair: Some(("v1".into(), "v4".into())),
            ..cfg()
        },
    )
    .unwrap();
    let b = r.bounds.unwrap();
    assert!(!b.applies && b.z_min.is_none() && b.detail.contains("positive network"));
    let e = analyze(
        &paper("sec5.cir"),
        &Config {
            pair: Some(("v1".into(), "nope".into())),
            ..cfg()
        },
    )
    .unwrap_err();
    assert!(e.contains("no node named `nope`"), "{e}");
    // Strictly positive: every constraint is 0, so the limit difference is 0.
    let r = analyze(
        &paper("sec5.cir"),
        &Config {
            pair: Some(("v1".into(), "v11".into())),
            ..cfg()
        },
    )
    .unwrap();
    let b = r.bounds.unwrap();
    assert_eq!((b.z_min, b.z_max), (Some(0.0), Some(0.0)));
}
