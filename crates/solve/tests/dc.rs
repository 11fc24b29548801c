//! DC engine against independent oracles: dense pseudoinverses, closed forms,
//! piecewise-linear solutions, the paper's cocontent example.

use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
mod common;

use common::oracle::{effective_resistance, random_network, series_mu, SEC5_PATH};
use common::{alg1, circuit};
use sncircuit_solve::op::{operating_point, OpSolution};
use sncircuit_solve::sweep::{grid, sweep, SweepSpec};
use sncircuit_solve::system::SweepParam;

/// Tight tolerances for accuracy tests.
const TIGHT: &str = ".options reltol=1e-11 vntol=1e-13 abstol=1e-14\n";

/// Tolerances that imply the 1e-8 relative accuracy the power-chain tests
/// check at every point, including ζ = 10⁻¹²: Newton stops once the KCL
/// residual and every tension error are below abstol + reltol·scale and
/// vntol + reltol·|v|, so vntol must be ≪ 10⁻⁸·|v| at the smallest tension
/// swept. (With vntol = 10⁻¹³ a tension error of 10⁻¹³ at ζ = 10⁻⁹ — 10⁻⁴
/// relative — is within tolerance; an extra confirming iteration used to
/// hide that.)
const TIGHT_NEAR_ZERO: &str = ".options reltol=1e-11 vntol=1e-20 abstol=1e-22\n";

/// Every operating point must meet its own KCL tolerance.
fn assert_kcl(s: &OpSolution) {
    let t = s.tolerances;
    assert!(
        s.residual_rel <= t.reltol || s.residual_abs <= t.abstol * 10.0,
        "KCL residual {} A (rel {}) above tolerance",
        s.residual_abs,
        s.residual_rel
    );
}

#[test]
fn linear_random_graphs_match_effective_resistance() {
    // Oracle: ζ / r_pq from a dense pseudoinverse. Tolerance 1e-9 relative:
    // the pseudoinverse of a well-conditioned 50–500 node Laplacian is
    // accurate to ~1e-12, the sparse solve to rounding.
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    for &n in &[50usize, 120, 500] {
        let edges = random_network(&mut rng, n, n, 0.2..5.0);
        let mut text = String::from("random linear\n");
        for (k, (a, b, w)) in edges.iter().enumerate() {
            text.push_str(&format!("R{k} n{a} n{b} {}\n", 1.0 / w));
        }
        text.push_str(TIGHT);
        let c = circuit(&text);
        let (p, q) = (3usize, n - 2);
        let r = effective_resistance(n, &edges, p, q);
        let pts = alg1(
            &c,
            &format!("n{p}"),
            &format!("n{q}"),
            grid(-10.0, 10.0, Some(9), None).unwrap(),
        );
        for (z, mu) in pts {
            let want = z / r;
            let err = if want == 0.0 {
                mu.abs()
            } else {
                ((mu - want) / want).abs()
            };
            assert!(err <= 1e-9, "n={n} ζ={z}: μ={mu} want {want} (rel {err:e})");
        }
    }
}

#[test]
fn sec5_path_matches_series_closed_form() {
    // The bundled section V network: only the v1–v4 path e1–e3 carries
    // current, so F_e is the series combination ζ = Σ (μ/w_k)^{1/α_k}.
    // Tolerance 1e-8 relative at every point, including points near ζ = 0.
    let text = sncircuit_model::gen::paper_sec5().replace(
        ".options reltol=1e-6 abstol=1e-12 vntol=1e-9",
        TIGHT_NEAR_ZERO.trim(),
    );
    let c = circuit(&text);
    let mut values = grid(-100.0, 100.0, Some(201), None).unwrap();
    values.extend([-1e-6, -1e-9, 1e-12, 1e-9, 3e-7, 1e-4]);
    values.sort_by(f64::total_cmp);
    let pts = alg1(&c, "v1", "v4", values);
    for (z, mu) in pts {
        let want = series_mu(z, &SEC5_PATH);
        if z == 0.0 {
            assert!(mu.abs() < 1e-14, "ζ=0: μ={mu}");
            continue;
        }
        let err = ((mu - want) / want).abs();
        assert!(err <= 1e-8, "ζ={z}: μ={mu} want {want} (rel {err:e})");
    }
}

#[test]
fn power_chains_with_every_alpha() {
    // Chains of 2–5 power-law edges with α from 0.2 to 1.5.
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for len in 2..=5 {
        let w: Vec<f64> = (0..len).map(|_| rng.random_range(0.5..4.0)).collect();
        let a: Vec<f64> = (0..len)
            .map(|_| [0.2, 0.35, 0.5, 0.8, 1.0, 1.5][rng.random_range(0..6)])
            .collect();
        let mut text = String::from("chain\n.model f power(w=1 alpha=1)\n");
        for k in 0..len {
            text.push_str(&format!(
                "R{k} c{k} c{} f w={} alpha={}\n",
                k + 1,
                w[k],
                a[k]
            ));
        }
        text.push_str(TIGHT_NEAR_ZERO);
        let c = circuit(&text);
        let pts = alg1(
            &c,
            "c0",
            &format!("c{len}"),
            vec![-50.0, -3.0, -1e-5, 0.0, 2e-8, 0.5, 7.0, 80.0],
        );
        let chain: Vec<(f64, f64)> = w.iter().copied().zip(a.iter().copied()).collect();
        for (z, mu) in pts {
            let want = series_mu(z, &chain);
            let err = if z == 0.0 {
                mu.abs()
            } else {
                ((mu - want) / want).abs()
            };
            assert!(
                err <= 1e-8,
                "len {len} w {w:?} α {a:?} ζ={z}: μ={mu} want {want}"
            );
        }
    }
}

#[test]
fn parallel_edges_add_currents() {
    // μ̄(ζ) = Σ ψ_k(ζ) for edges in parallel; tolerance 1e-10 relative.
    let text = format!(
        "parallel\n.model p power(w=2 alpha=0.3)\n.model d deadzone(w=1.5 d=0.7)\n.model t tanh(is=0.8 vs=0.4)\n\
         R1 a b p\nR2 a b d\nR3 a b t\nR4 a b 4\n{TIGHT}"
    );
    let c = circuit(&text);
    let f: Vec<_> = c.edges.iter().map(|e| e.func.clone()).collect();
    for (z, mu) in alg1(
        &c,
        "a",
        "b",
        vec![-9.0, -0.5, -1e-7, 0.0, 0.3, 0.69, 0.71, 5.0],
    ) {
        let want: f64 = f.iter().map(|g| g.eval(z)).sum();
        let err = if want == 0.0 {
            mu.abs()
        } else {
            ((mu - want) / want).abs()
        };
        assert!(err <= 1e-10, "ζ={z}: μ={mu} want {want}");
    }
}

#[test]
fn deadzone_chain_is_flat_exactly_where_predicted() {
    // Two dead zones (d = 0.5, 1.2) and a linear edge in series: μ̄ = 0 for
    // |ζ| ≤ 1.7, and (|ζ| − 1.7)/(1/w1 + 1/w2 + 1/w3) beyond.
    let text = format!(".\n.model d1 deadzone(w=2 d=0.5)\n.model d2 deadzone(w=1 d=1.2)\nR1 a b d1\nR2 b c d2\nR3 c d 0.25\n{TIGHT}");
    let c = circuit(&text);
    let g = 1.0 / (1.0 / 2.0 + 1.0 + 0.25);
    let values = grid(-4.0, 4.0, Some(161), None).unwrap();
    for (z, mu) in alg1(&c, "a", "d", values) {
        let want = z.signum() * (z.abs() - 1.7).max(0.0) * g;
        if z.abs() < 1.7 - 1e-9 {
            assert!(mu.abs() <= 1e-12, "flat part ζ={z}: μ={mu}");
        } else {
            assert!(
                (mu - want).abs() <= 1e-9 * (1.0 + want.abs()),
                "ζ={z}: μ={mu} want {want}"
            );
        }
    }
}

#[test]
fn chua_diode_in_series_with_a_resistor() {
    // Ideal Chua diode (ga = −0.5, gb = −0.2, bp = 1) in series with 1 Ω:
    // V = v_d + ψ(v_d), strictly increasing since 1 + ψ' > 0, so the
    // piecewise-linear solution is unique: v_d = V/(1 + ga) for
    // |V| ≤ bp(1 + ga), else from the outer segment.
    let text = format!(
        "chua\n.model cd chua(ga=-0.5 gb=-0.2 bp=1)\nR1 a m cd\nR2 m 0 1\nV1 a 0 0\n{TIGHT}"
    );
    let c = circuit(&text);
    let (ga, gb, bp) = (-0.5f64, -0.2f64, 1.0f64);
    for v in [-6.0, -1.0, -0.2, 0.0, 0.4, 0.5, 0.7, 3.0, 10.0] {
        let mut c2 = c.clone();
        c2.vsources[0].value = v;
        let s = operating_point(&c2, Default::default()).unwrap();
        assert_kcl(&s);
        let vd = if v.abs() <= bp * (1.0 + ga) {
            v / (1.0 + ga)
        } else {
            // v = vd + gb·vd + sgn·(ga − gb)·bp
            (v - v.signum() * (ga - gb) * bp) / (1.0 + gb)
        };
        assert!(
            (s.tensions[0] - vd).abs() <= 1e-10 * (1.0 + vd.abs()),
            "V={v}: v_d={} want {vd}",
            s.tensions[0]
        );
    }
}

#[test]
fn paper_cocontent_example() {
    let c = circuit(&sncircuit_model::gen::paper_cocontent());
    let s = operating_point(&c, Default::default()).unwrap();
    assert_kcl(&s);
    // ζ1 = 2, ζ2 = 1, μ1 = μ2 = 1, cocontent 1.5 (paper, the example after
    // the cocontent lemma); linear edges, so rounding-level agreement.
    assert!((s.tensions[0] - 2.0).abs() < 1e-12 && (s.tensions[1] - 1.0).abs() < 1e-12);
    assert!((s.flows[0] - 1.0).abs() < 1e-12 && (s.flows[1] - 1.0).abs() < 1e-12);
    assert!((s.cocontent - 1.5).abs() < 1e-12);
    assert!((s.source_currents[0] - 1.0).abs() < 1e-12);
}

proptest! {
    /// Any other KVL-consistent tension vector (ζ1 + ζ2 = 3) has a larger
    /// cocontent than the operating point (the cocontent lemma).
    #[test]
    fn cocontent_is_minimal_at_the_operating_point(z1 in -50.0f64..50.0) {
        let c = circuit(&sncircuit_model::gen::paper_cocontent());
        let g = c.edges[0].func.cocontent(z1) + c.edges[1].func.cocontent(3.0 - z1);
        prop_assert!(g >= 1.5 - 1e-12);
        if (z1 - 2.0).abs() > 1e-3 {
            prop_assert!(g > 1.5);
        }
    }

    /// The same on random monotone networks: perturbing the operating point's
    /// potentials (keeping the sources' KVL) never lowers the cocontent.
    #[test]
    fn cocontent_minimal_random(seed in 0u64..200) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let n = 8;
        let mut text = String::from("r\n.model p power(w=1 alpha=0.5)\n.model d deadzone(w=1 d=0.3)\n");
        for i in 1..n {
            let j = rng.random_range(0..i);
            let fam = ["p", "d"][rng.random_range(0..2)];
            text.push_str(&format!("R{i} n{j} n{i} {fam} w={}\n", rng.random_range(0.5..2.0)));
        }
        text.push_str(&format!("Rx n0 n{} 2\nV1 n0 n{} {}\n{TIGHT}", n - 1, n / 2, rng.random_range(-5.0..5.0)));
        let c = circuit(&text);
        let s = operating_point(&c, Default::default()).unwrap();
        let g0 = s.cocontent;
        let y0 = s.potentials.clone();
        for _ in 0..10 {
            let mut y = y0.clone();
            for (k, v) in y.iter_mut().enumerate() {
                // n0 and n{n/2} are tied by the source: move both together.
                if k != 0 && k != n / 2 {
                    *v += rng.random_range(-0.5..0.5);
                }
            }
            let g: f64 = c.edges.iter().map(|e| {
                let (a, b) = (e.a.node().map(|i| y[i]).unwrap_or(0.0), e.b.node().map(|i| y[i]).unwrap_or(0.0));
                e.func.cocontent(a - b)
            }).sum();
            prop_assert!(g >= g0 - 1e-9 * (1.0 + g0.abs()), "perturbed cocontent {} < {}", g, g0);
        }
    }
}

#[test]
fn all_tensions_zero_at_the_solution() {
    // Power laws (α down to 0.2) with no sources: the operating point has
    // every tension at 0, where every slope is infinite.
    let c = circuit(&sncircuit_model::gen::paper_sec5());
    let s = operating_point(&c, Default::default()).unwrap();
    assert_kcl(&s);
    assert!(
        s.tensions.iter().all(|v| v.abs() < 1e-300),
        "{:?}",
        s.tensions
    );
    assert!(s.flows.iter().all(|v| v.abs() < 1e-300));
    // The same with a grounded network and zero-valued sources.
    let text = format!(".\n.model f power(w=2 alpha=0.2)\nR1 a b f\nR2 b c f\nR3 c a f\nR4 c 0 f\nV1 a 0 0\nI1 0 b 0\n{TIGHT}");
    let s = operating_point(&circuit(&text), Default::default()).unwrap();
    assert_kcl(&s);
    assert!(s.potentials.iter().all(|v| *v == 0.0));
}

#[test]
fn dead_zone_leaves_a_node_floating() {
    // Node f hangs from b through a dead zone only; at the solution its
    // tension is inside the zone, so its potential is not determined by KCL
    // (any value within 1 V of b). The solver must converge and keep it
    // within the zone.
    let text = format!(
        ".\n.model d deadzone(w=1 d=1)\nR1 a b 1\nR2 b 0 1\nR3 b f d\nR4 f g d\nV1 a 0 10\n{TIGHT}"
    );
    let c = circuit(&text);
    let s = operating_point(&c, Default::default()).unwrap();
    assert_kcl(&s);
    let (b, f) = (c.node("b").unwrap(), c.node("f").unwrap());
    assert!((s.potentials[b] - 5.0).abs() < 1e-9);
    assert!((s.potentials[f] - s.potentials[b]).abs() <= 1.0 + 1e-12);
    // And with the node driven into the zone by a current source balanced by
    // nothing else: an injected current must leave through the dead zone.
    let text = format!(".\n.model d deadzone(w=2 d=1)\nR1 b 0 1\nR3 b f d\nI1 0 f 0.5\n{TIGHT}");
    let c = circuit(&text);
    let s = operating_point(&c, Default::default()).unwrap();
    assert_kcl(&s);
    // 0.5 A through the dead zone: tension 1 + 0.5/2; b at 0.5 V.
    let (b, f) = (c.node("b").unwrap(), c.node("f").unwrap());
    assert!((s.potentials[b] - 0.5).abs() < 1e-9 && (s.potentials[f] - 0.5 - 1.25).abs() < 1e-9);
}

#[test]
fn tunnel_diode_fold_is_reported_and_both_branches_traced() {
    // A tunnel diode in series with 500 Ω: V = v + R·ψ(v) is not monotone in
    // v (R·min ψ' < −1 in the valley), so the sweep of V folds twice.
    let text = ".\n.model td tunnel(ip=1m vp=0.1 is=1e-12 vt=0.026)\nR1 a m td\nR2 m 0 500\nV1 a 0 0\n.options reltol=1e-9 vntol=1e-12 abstol=1e-15\n";
    let c = circuit(text);
    let f = c.edges[0].func.clone();
    let spec = SweepSpec {
        param: SweepParam::VSource(0),
        values: grid(0.0, 1.2, Some(121), None).unwrap(),
        record: vec![c.node("m").unwrap()],
    };
    let r = sweep(&c, &spec, Default::default()).unwrap();
    assert!(r.arclength);
    assert_eq!(r.folds.len(), 2, "folds: {:?}", r.folds);
    // The folds are where dV/dv = 1 + R ψ'(v) = 0; check their V against a
    // dense scan of the exact relation.
    let mut extrema = Vec::new();
    let (mut prev_v, mut prev_d) = (0.0, 1.0);
    for k in 1..200000 {
        let v = k as f64 * 1e-5;
        let d = 1.0 + 500.0 * f.eval_slope(v).1;
        if d * prev_d < 0.0 {
            let vm = 0.5 * (v + prev_v);
            extrema.push(vm + 500.0 * f.eval(vm));
        }
        prev_v = v;
        prev_d = d;
    }
    assert_eq!(extrema.len(), 2);
    for (fold, want) in r.folds.iter().zip(&extrema) {
        assert!(
            (fold.value - want).abs() < 5e-3,
            "fold at {} want {}",
            fold.value,
            want
        );
    }
    // Points on three branches; each satisfies V = v_d + R·ψ(v_d).
    let branches: std::collections::BTreeSet<usize> = r.points.iter().map(|p| p.branch).collect();
    assert_eq!(branches.len(), 3);
    for p in &r.points {
        let vm = p.recorded[0];
        let vd = p.value - vm;
        assert!((p.value - vd - 500.0 * f.eval(vd)).abs() < 1e-7, "{p:?}");
        assert!((p.response - f.eval(vd)).abs() < 1e-9);
    }
    // Between the folds there are several flows for one V.
    let (lo, hi) = (extrema[1].min(extrema[0]), extrema[1].max(extrema[0]));
    let mid = 0.5 * (lo + hi);
    let near: Vec<&_> = r
        .points
        .iter()
        .filter(|p| (p.value - mid).abs() < (hi - lo) / 2.0)
        .collect();
    let bs: std::collections::BTreeSet<usize> = near.iter().map(|p| p.branch).collect();
    assert!(
        bs.len() >= 2,
        "hysteresis window traced on several branches"
    );
}

#[test]
fn source_currents_and_pins() {
    // A floating component is pinned at the sweep's Q terminal; the sweep
    // source's current is the flow into the network.
    let c = circuit(&format!(".\nR1 a b 2\nR2 b c 2\nR3 a c 4\n{TIGHT}"));
    let pts = alg1(&c, "a", "c", vec![3.0]);
    // r_ac = (2+2)||4 = 2 Ω.
    assert!((pts[0].1 - 1.5).abs() < 1e-12);
}
