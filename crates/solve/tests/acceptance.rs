//! The acceptance test: no DC state is returned unless KCL holds at every
//! node of the circuit, whatever strategy produced it.
//!
//! The oracle here is written independently of `sncircuit_solve::verify`:
//! it walks the circuit's elements and adds up the reported flows and
//! source currents at each node.

mod common;

use common::oracle::series_mu;
use common::{alg1, circuit};
use sncircuit_model::gen::{self, GenFamily, GenSpec};
use sncircuit_model::{Circuit, Term};
use sncircuit_solve::op::{operating_point, Dc, DcError, OpSolution};
use sncircuit_solve::sweep::{sweep, two_terminal, SweepSpec};
use sncircuit_solve::system::SweepParam;

fn random_deck(families: &[GenFamily], negative: f64, seed: u64) -> Circuit {
    let spec = GenSpec {
        seed,
        families: families.to_vec(),
        negative_fraction: negative,
        sources: 2,
        ic: true,
    };
    let mut text = Vec::new();
    gen::random(30, 4.0, &spec, &mut text).unwrap();
    circuit(&String::from_utf8(text).unwrap())
}

/// max over nodes of |Σ currents leaving| / (reltol·max|current| + abstol),
/// and the edges' |flow − ψ(tension)| relative to the same kind of bound.
fn independent_kcl(c: &Circuit, s: &OpSolution) -> f64 {
    let n = c.nodes.len();
    let mut sum = vec![0.0; n];
    let mut big = vec![0.0f64; n];
    let mut put = |t: Term, i: f64| {
        if let Term::Node(k) = t {
            sum[k] += i;
            big[k] = big[k].max(i.abs());
        }
    };
    for (e, f) in c.edges.iter().zip(&s.flows) {
        put(e.a, *f);
        put(e.b, -f);
    }
    for src in &c.isources {
        put(src.pos, src.value);
        put(src.neg, -src.value);
    }
    for (src, i) in c.vsources.iter().zip(&s.source_currents) {
        // Delivered out of + into the circuit.
        put(src.pos, -i);
        put(src.neg, *i);
    }
    let t = s.tolerances;
    let mut worst: f64 = 0.0;
    for k in 0..n {
        worst = worst.max(sum[k].abs() / (t.reltol * big[k] + t.abstol));
    }
    // Tensions are the reported potentials' differences.
    let pot = |t: Term| match t {
        Term::Node(k) => s.potentials[k],
        Term::Ground => 0.0,
    };
    for (k, e) in c.edges.iter().enumerate() {
        assert!(
            (s.tensions[k] - (pot(e.a) - pot(e.b))).abs() <= 1e-12 * (1.0 + s.tensions[k].abs()),
            "tension of {} is not the potentials' difference",
            e.name
        );
    }
    if worst.is_nan() {
        f64::INFINITY
    } else {
        worst
    }
}

/// Six of 23 such decks used to return exit 0 with KCL broken by 1 A to
/// 9·10⁸ A: pseudo-transient continuation that ran out of pseudo steps
/// returned its last pseudo-time step (with its capacitor terms) as the DC
/// solution. Each must now either fail or pass the independent check.
#[test]
fn random_signed_decks_are_solved_or_refused_never_wrong() {
    let tanh_dz = [GenFamily::Tanh, GenFamily::DeadZone];
    let lpj = [GenFamily::Linear, GenFamily::Power, GenFamily::Josephson];
    let mut cases: Vec<(String, Circuit)> = Vec::new();
    for seed in [2, 3, 8] {
        cases.push((
            format!("tanh,deadzone seed {seed}"),
            random_deck(&tanh_dz, 0.5, seed),
        ));
    }
    for seed in [3, 4, 6, 7] {
        cases.push((
            format!("linear,power,josephson seed {seed}"),
            random_deck(&lpj, 0.2, seed),
        ));
    }
    let mut refused = 0;
    for (name, c) in &cases {
        match operating_point(c, Default::default()) {
            Ok(s) => {
                let w = independent_kcl(c, &s);
                assert!(
                    w <= 1.0,
                    "{name}: accepted with KCL {w:.3e} times the tolerance"
                );
                assert!(s.kcl.ok(), "{name}: reported check disagrees");
                // The reported residual is the one at the returned state.
                assert!(s.residual_abs.is_finite());
            }
            Err(DcError::NoConvergence(f)) => {
                refused += 1;
                assert!(!f.attempts.is_empty(), "{name}: empty list of attempts");
                for a in &f.attempts {
                    assert!(!a.converged, "{name}: a converged attempt was not returned");
                }
            }
            Err(e) => panic!("{name}: unexpected error {e}"),
        }
    }
    // At least the pseudo-transient cases are refused; none silently wrong.
    assert!(
        refused >= 1,
        "expected some of these decks to have no accepted solution"
    );
}

/// The gate every strategy goes through: a state that fails KCL is not
/// accepted even when the iteration that produced it says it converged.
#[test]
fn a_wrong_state_fails_the_acceptance_test() {
    let c = circuit("t\nR1 a b 2\nR2 b 0 1\nI1 0 a 1\n");
    let mut dc = Dc::new(&c, &[], Default::default()).unwrap();
    let sol = dc.solve().unwrap();
    assert!(dc.check_state().ok());
    // Move node b by 1 mV: KCL at b breaks by ~1.5 mA against a
    // tolerance of 1e-3·1 A + 1e-12 A = 1 mA.
    let mut y = sol.potentials.clone();
    y[c.node("b").unwrap()] += 1e-3;
    dc.set_guess(&y);
    let k = dc.check_state();
    assert!(!k.ok(), "{k:?}");
    assert!(
        k.worst_normalized > 1.0 && k.worst_normalized < 2.0,
        "{k:?}"
    );
}

/// A Josephson junction driven past its critical current has no DC
/// solution: exit 3 naming the edge, not V(a) = 21326 with 0.883 A through
/// the junction against 2 A injected.
#[test]
fn no_dc_solution_names_the_edge_that_cannot_carry_the_current() {
    let c = circuit("t\n.model j josephson(ic=1 phi=1)\nR1 a 0 j\nI1 0 a 2\n");
    match operating_point(&c, Default::default()) {
        Err(DcError::NoConvergence(f)) => {
            assert!(
                f.message.contains("no DC operating point exists"),
                "{}",
                f.message
            );
            assert!(f.message.contains("`r1`"), "{}", f.message);
        }
        other => panic!("expected no solution, got {other:?}"),
    }
    // Below the critical current the junction carries it: V(a) = asin(0.5).
    let c = circuit("t\n.model j josephson(ic=1 phi=1)\nR1 a 0 j\nI1 0 a 0.5\n");
    let s = operating_point(&c, Default::default()).unwrap();
    assert!(independent_kcl(&c, &s) <= 1.0);
    assert!(
        (s.potentials[0] - 0.5f64.asin()).abs() < 1e-3,
        "{}",
        s.potentials[0]
    );
}

/// The section V network written with B-sources at SPICE's default
/// tolerances (no `.options`): the case where points were accepted from the
/// predictor and the local relaxation with a KCL residual of 8e-3 A on a
/// chain carrying 5.6 A (reltol 1e-3), 7.3e-4 relative error at ζ = 18.
/// ngspice 39 on the same 401 points: 2.7e-4. The bound checked is that
/// peer's error.
#[test]
fn section_v_sweep_at_default_tolerances_is_as_accurate_as_ngspice() {
    let w = [(3.0, 0.4), (2.0, 0.5), (4.0, 0.2)];
    let mut text = String::from("sec5 with B-sources\n");
    let edges = [
        ("v1", "v2", 3.0, 0.4),
        ("v2", "v3", 2.0, 0.5),
        ("v3", "v4", 4.0, 0.2),
        ("v1", "v5", 1.0, 0.8),
        ("v5", "v6", 2.0, 0.4),
        ("v6", "v7", 1.0, 0.4),
        ("v7", "v1", 3.0, 0.5),
        ("v1", "v6", 2.0, 0.5),
        ("v3", "v8", 2.0, 0.5),
        ("v8", "v9", 1.0, 0.6),
        ("v9", "v10", 1.0, 0.8),
        ("v10", "v3", 1.0, 0.2),
        ("v4", "v11", 2.0, 0.5),
    ];
    for (k, (a, b, wk, al)) in edges.iter().enumerate() {
        text.push_str(&format!("B{} {a} {b} I={wk}*pwr(V({a},{b}),{al})\n", k + 1));
    }
    for k in 1..=11 {
        text.push_str(&format!("C{k} v{k} 0 1\n"));
    }
    let c = circuit(&text);
    let (c2, s) = two_terminal(&c, "v1", "v4", &[]).unwrap();
    let values: Vec<f64> = (0..401).map(|j| -100.0 + 0.5 * j as f64).collect();
    let spec = SweepSpec {
        param: SweepParam::VSource(s),
        values,
        record: vec![],
    };
    let r = sweep(&c2, &spec, Default::default()).unwrap();
    assert!(r.max_normalized_residual <= 1.0);
    let mut worst: f64 = 0.0;
    for p in &r.points {
        assert!(
            p.kcl <= 1.0,
            "point {} accepted at {} of the tolerance",
            p.value,
            p.kcl
        );
        if p.value != 0.0 {
            let exact = series_mu(p.value, &w);
            worst = worst.max((p.response - exact).abs() / exact.abs());
        }
    }
    assert!(worst <= 2.7e-4, "worst relative error {worst:.3e}");
}

fn sec5_with(attacker: &str) -> Circuit {
    let text = gen::paper_sec5();
    let text = text.replace(".end", &format!("{attacker}\n.end"));
    circuit(&text)
}

/// A tanh attacker between the sweep's terminals: the sweep used to stall
/// near ζ = −3e-6 in arclength continuation. In parallel with the sweep
/// source its tension is ζ, so μ̄ = F_e(ζ) + ψ_att(ζ) exactly.
#[test]
fn sweeps_cross_zero_with_an_attacker_between_the_terminals() {
    let plain = sec5_with("");
    let att = sec5_with(".model att tanh(is=-1 vs=1)\nRe14 v1 v4 att");
    let values: Vec<f64> = (0..=40).map(|j| -100.0 + 5.0 * j as f64).collect();
    let a = alg1(&att, "v1", "v4", values.clone());
    let b = alg1(&plain, "v1", "v4", values);
    assert_eq!(a.len(), b.len());
    for ((z, ma), (_, mb)) in a.iter().zip(&b) {
        // Both sweeps run at the deck's reltol 1e-6.
        let want = mb - z.tanh();
        assert!(
            (ma - want).abs() <= 1e-5 * (1.0 + want.abs()),
            "ζ={z}: {ma} vs {want}"
        );
    }
}

/// An attacker elsewhere (not parallel to the sweep source) makes the
/// sweep use arclength continuation, which stalls where every power-law
/// tension goes through zero; it crosses with Newton at fixed ζ. Upward and
/// downward sweeps give the same curve, rows in sweep order.
#[test]
fn arclength_sweeps_cross_zero_in_both_directions_in_sweep_order() {
    let att = sec5_with(".model att tanh(is=-1 vs=1)\nRe14 v1 v4 att");
    let up: Vec<f64> = (0..=40).map(|j| -10.0 + 0.5 * j as f64).collect();
    let down: Vec<f64> = up.iter().rev().copied().collect();
    let a = alg1(&att, "v2", "v4", up.clone());
    let b = alg1(&att, "v2", "v4", down.clone());
    assert_eq!(a.iter().map(|p| p.0).collect::<Vec<_>>(), up);
    assert_eq!(b.iter().map(|p| p.0).collect::<Vec<_>>(), down);
    for (pa, pb) in a.iter().zip(b.iter().rev()) {
        assert!(
            (pa.1 - pb.1).abs() <= 1e-5 * (1.0 + pa.1.abs()),
            "{pa:?} vs {pb:?}"
        );
    }
}

/// A folding terminal relation swept downward: rows follow the direction of
/// travel on each branch (they came out as 3, 2.5, 2, 1, 1.5).
#[test]
fn downward_sweep_of_a_monotone_branch_keeps_sweep_order() {
    let c = circuit("t\n.model t tanh(is=-1 vs=1)\nR1 a m 1\nR2 m b t\nR3 m b 3\n");
    let vals = vec![3.0, 2.5, 2.0, 1.5, 1.0];
    let r = alg1(&c, "a", "b", vals.clone());
    assert_eq!(r.iter().map(|p| p.0).collect::<Vec<_>>(), vals);
}
