//! Convergence tests of the Newton iterations, as in SPICE: the
//! tolerance-weighted residual merit the line searches minimise, the KCL
//! and branch-equation residual tests, SPICE's device-current test, the
//! step test, and the [`Report`] of where a run ended.

use super::{evaluate, Edges, Extra, Report, State, Tol, Work};
use crate::system::System;

/// DC Newton runs stop when the KCL residual is below this fraction of the
/// acceptance tolerance reltol·max|i| + abstol ([`crate::verify`]).
/// SPICE over-solves by taking at least two full Newton iterations per
/// point, so its last iterate is typically far inside the tolerance; the
/// cheap paths here (a sweep's predictor within tolerance, chord steps,
/// local relaxation) land just inside it instead. Measured with
/// `python3 bench/accuracy.py` (the section V sweep at SPICE's default
/// tolerances, worst relative error against the closed form) and the
/// 201-point sweep of the 10⁴-node power-law network of `bench/run.py`
/// (error against a reltol 10⁻¹⁰ reference, factorisations per point):
///
/// | margin | section V | ngspice | 10⁴ error | 10⁴ factorisations |
/// |---|---|---|---|---|
/// | 1   | 5.1e-4 | 2.7e-4 | 1.8e-7 | 1.65 |
/// | 0.3 | 1.6e-4 |        | 3.4e-9 | 1.84 |
/// | 0.1 | 1.1e-4 |        | 9.0e-10 | 2.01 |
pub const DC_RESIDUAL_MARGIN: f64 = 0.3;

/// Per-unknown weights 1/(abstol + reltol·scale) of the residual merit.
pub(super) struct Weights {
    wr: Vec<f64>,
    /// The tolerances the weights were made from.
    pub(super) tol: Tol,
}

/// The weights of the residual at the last evaluation (its scale, w.scale).
pub(super) fn weights(tol: &Tol, w: &Work) -> Weights {
    Weights {
        wr: w
            .scale
            .iter()
            .map(|s| 1.0 / (tol.abstol + tol.reltol * s))
            .collect(),
        tol: *tol,
    }
}

/// Weight of a current-controlled edge's mismatch v − v̂.
#[inline]
fn wm(tol: &Tol, v: f64, vh: f64) -> f64 {
    1.0 / (tol.vntol + tol.reltol * v.abs().max(vh.abs()))
}

/// Merit (the sum of squared weighted residuals and mismatches) and the
/// largest scaled components: (merit, worst residual, its unknown, worst
/// mismatch, its edge).
pub(super) fn merit(
    tol: &Tol,
    edges: &Edges,
    wt: &Weights,
    r: &[f64],
    v: &[f64],
    vhat: &[f64],
) -> (f64, f64, usize, f64, usize) {
    let mut m = 0.0;
    let (mut worst_r, mut wr_i) = (0.0f64, 0usize);
    for (k, &rk) in r.iter().enumerate() {
        let s = rk * wt.wr[k];
        m += s * s;
        if s.abs() > worst_r {
            worst_r = s.abs();
            wr_i = k;
        }
    }
    let (mut worst_m, mut wm_i) = (0.0f64, 0usize);
    for k in 0..v.len() {
        if edges.cc[k] {
            let s = (v[k] - vhat[k]) * wm(tol, v[k], vhat[k]);
            m += s * s;
            if s.abs() > worst_m {
                worst_m = s.abs();
                wm_i = k;
            }
        }
    }
    (m, worst_r, wr_i, worst_m, wm_i)
}

/// Fills the residual fields of `rep` from the last evaluation.
pub(super) fn fill_report(rep: &mut Report, tol: &Tol, edges: &Edges, w: &Work, vhat: &[f64]) {
    let wt = weights(tol, w);
    let (_, wr, wri, wmm, wmi) = merit(tol, edges, &wt, &w.r, &w.v, vhat);
    // NaN-propagating maximum (f64::max would drop a NaN residual and report
    // the state as settled).
    rep.residual_abs = w.r.iter().fold(0.0, |a: f64, b| {
        if a.is_nan() || b.is_nan() {
            f64::NAN
        } else {
            a.max(b.abs())
        }
    });
    rep.residual_rel =
        w.r.iter()
            .zip(&w.scale)
            .map(|(r, s)| {
                if *s > 0.0 {
                    r.abs() / s
                } else if *r == 0.0 {
                    0.0
                } else {
                    1.0
                }
            })
            .fold(0.0, f64::max);
    rep.mismatch = (0..w.v.len())
        .filter(|&k| edges.cc[k])
        .map(|k| (w.v[k] - vhat[k]).abs())
        .fold(0.0, f64::max);
    rep.worst_var = (!w.r.is_empty() && wr > 0.0).then_some(wri);
    rep.worst_edge = (wmm > 0.0).then_some(wmi);
}

/// Evaluates the state and returns its tolerance-weighted residual merit.
pub fn merit_at(
    sys: &System,
    edges: &Edges,
    st: &mut State,
    extra: &Extra,
    tol: &Tol,
    w: &mut Work,
) -> f64 {
    if evaluate(sys, edges, st, extra, w).is_some() {
        return f64::INFINITY;
    }
    let wt = weights(tol, w);
    let m = merit(tol, edges, &wt, &w.r, &w.v, &st.vhat).0;
    if m.is_finite() {
        m
    } else {
        f64::INFINITY
    }
}

/// Whether the current evaluation meets the residual tolerances.
pub(super) fn residual_ok(tol: &Tol, edges: &Edges, w: &Work, vhat: &[f64]) -> bool {
    for (k, &r) in w.r.iter().enumerate() {
        // Written as !(≤) so that a NaN residual fails the test.
        if !(r.abs() <= tol.abstol + tol.reltol * w.scale[k] + w.floor[k]) {
            return false;
        }
    }
    for k in 0..w.v.len() {
        if edges.cc[k]
            && !((w.v[k] - vhat[k]).abs()
                <= tol.vntol + tol.reltol * w.v[k].abs().max(vhat[k].abs()))
        {
            return false;
        }
    }
    true
}

/// SPICE's device-current tests, each within `reltol·max(|i|, I_node) +
/// abstol`, where I_node is the total current at the less busy end of the
/// edge (an edge carrying a tiny current is settled when its error is
/// negligible for the KCL of its nodes):
/// - a voltage-controlled edge's current at the new iterate agrees with the
///   linearisation the step was computed from, i_prev + g_prev·(v − v_prev)
///   (SPICE's diode `convTest`);
/// - a current-controlled edge's current is an unknown of the mixed system:
///   it changed by at most the tolerance since the previous iterate
///   (SPICE's test of branch-current unknowns), or its branch equation holds
///   to first order in current terms, |ψ'(v̂)·(v − v̂)| within the tolerance.
///
/// A change no larger than what one rounding error of the edge's tension
/// would cause, |ψ(v ± δv) − ψ(v)| with δv = 8ε·(|y_a| + |y_b|) the rounding
/// error of a tension computed from node potentials, also counts as settled:
/// the potentials cannot determine the current more finely. (A power-law
/// edge with α = 0.3 and w = 3 carries 10⁻⁴ A at 10⁻¹⁴ V; in a network at a
/// few volts its current is fixed only to about 10⁻⁴ A.) Finally KCL closes
/// the test: an unsettled edge that is the only unsettled one at its less
/// busy end is fixed there, within that node's KCL tolerance (its own
/// I_node tolerance), by the settled currents of the other edges. In a
/// series chain whose tension crosses zero this is the edge at rounding-
/// level tension, whose node tension says nothing about its current, next
/// to a settled partner. Records this evaluation as the next one's
/// linearisation point.
pub(super) fn currents_settled(
    sys: &System,
    edges: &Edges,
    tol: &Tol,
    vhat: &[f64],
    w: &mut Work,
) -> bool {
    let mut unsettled = std::mem::take(&mut w.unsettled);
    unsettled.clear();
    for k in 0..w.i.len() {
        let cc = edges.cc[k];
        let at = if cc { vhat[k] } else { w.v[k] };
        let a = w.i[k];
        // A current-controlled edge's current is an unknown of the mixed
        // system (SPICE's test for branch currents: the change since the
        // previous iterate); a voltage-controlled one is tested against its
        // linearisation.
        let b = if cc {
            w.iprev[k]
        } else {
            w.iprev[k] + w.gprev[k] * (at - w.vprev[k])
        };
        w.iprev[k] = a;
        w.gprev[k] = w.g[k];
        w.vprev[k] = at;
        let (va, vb) = sys.edge_vars(k);
        let (node, end) = match (va, vb) {
            (Some(x), Some(y)) if w.scale[y] < w.scale[x] => (w.scale[y], Some(y)),
            (Some(x), Some(_)) | (Some(x), None) | (None, Some(x)) => (w.scale[x], Some(x)),
            (None, None) => (0.0, None),
        };
        let d = (a - b).abs();
        let itol = tol.reltol * node.max(a.abs()).max(b.abs()) + tol.abstol;
        if d <= itol || cc && (w.g[k] * (w.v[k] - at)).abs() <= itol {
            continue;
        }
        let dv = rounding(sys, &w.y, k);
        let res = (edges.value(k, at + dv) - a)
            .abs()
            .max((edges.value(k, at - dv) - a).abs());
        if d <= res {
            continue;
        }
        unsettled.push((k, end));
    }
    if !unsettled.is_empty() {
        // Unsettled edges per variable (both ends count).
        let mut count = std::collections::HashMap::new();
        for &(k, _) in &unsettled {
            let (va, vb) = sys.edge_vars(k);
            for v in [va, vb].into_iter().flatten() {
                *count.entry(v).or_insert(0usize) += 1;
            }
        }
        unsettled.retain(|&(k, end)| {
            let keep = end.is_none_or(|v| count[&v] > 1);
            if keep {
                log::debug!(
                    "  unsettled edge {k}: cc {} i {:e} v̂ {:e} node tension {:e}",
                    edges.cc[k],
                    w.i[k],
                    vhat[k],
                    w.v[k]
                );
            }
            keep
        });
    }
    let ok = unsettled.is_empty();
    w.unsettled = unsettled;
    ok
}

/// Rounding error of edge k's tension computed from the potentials y.
#[inline]
fn rounding(sys: &System, y: &[f64], k: usize) -> f64 {
    let (na, nb) = sys.edge_nodes(k);
    let a = na.map(|n| y[n].abs()).unwrap_or(0.0);
    let b = nb.map(|n| y[n].abs()).unwrap_or(0.0);
    8.0 * f64::EPSILON * (a + b)
}

/// Whether the step t·dx moved no unknown by more than reltol·|x| + vntol,
/// and its largest component.
pub(super) fn step_small(tol: &Tol, x: &[f64], dx: &[f64], t: f64) -> (bool, f64) {
    let mut small = true;
    let mut norm: f64 = 0.0;
    for k in 0..x.len() {
        let d = (t * dx[k]).abs();
        norm = norm.max(d);
        if d > tol.reltol * x[k].abs() + tol.vntol {
            small = false;
        }
    }
    (small, norm)
}
