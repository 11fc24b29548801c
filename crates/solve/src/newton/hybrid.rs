//! Hybrid (mixed) Newton, the workhorse: voltage-controlled edges at their
//! node tension, current-controlled ones through their evaluation tension
//! v̂ (see the [module overview](super)); damped by a backtracking line
//! search on the weighted residual, regularised by a Levenberg–Marquardt
//! shift, with chord steps while the iteration contracts fast.

use super::converge::{
    currents_settled, fill_report, merit, residual_ok, step_small, weights, Weights,
    DC_RESIDUAL_MARGIN,
};
use super::nodal::{trial_residual, trial_tensions};
use super::relax::relax;
use super::{evaluate, factor, Edges, Extra, Report, State, Tol, Work};
use crate::system::System;

/// Options of one hybrid Newton run.
#[derive(Debug, Clone, Copy)]
pub struct HybridOpts {
    /// Newton steps at most.
    pub max_iter: usize,
    /// Reuse the factorisation while the iteration contracts fast (chord steps).
    pub reuse: bool,
    /// Require at least one full step before declaring convergence.
    pub min_iter: usize,
    /// Apply SPICE's device-current test (DC). Transients judge convergence
    /// on potentials and the residual of the discretised equations instead:
    /// at consensus, power-law currents are set by rounding in the tensions.
    pub current_test: bool,
}

/// Hybrid Newton from `st`. On return `st` and `w` hold the last iterate
/// and its evaluation.
pub fn hybrid(
    sys: &System,
    edges: &Edges,
    st: &mut State,
    extra: &Extra,
    tol: &Tol,
    opts: HybridOpts,
    w: &mut Work,
) -> Report {
    let mut rep = Report::default();
    let f0 = w.lin.stats.factorizations;
    let mut lambda = tol.gmin.max(1e-300);
    let mut prev_norm = f64::INFINITY;
    // With CG a chord step costs as much as a Newton step (the solve
    // dominates and the preconditioner is cheap to rebuild): never reuse.
    let reuse = opts.reuse && w.lin.reuse_pays();
    let mut use_old_factor = reuse && w.is_factored();
    let mut last_step_small = opts.min_iter == 0;
    // At DC the residual is driven below DC_RESIDUAL_MARGIN times the
    // acceptance tolerance (see the constant).
    let rtol = if opts.current_test {
        Tol {
            reltol: tol.reltol * DC_RESIDUAL_MARGIN,
            abstol: tol.abstol * DC_RESIDUAL_MARGIN,
            ..*tol
        }
    } else {
        *tol
    };
    for iter in 0..=opts.max_iter {
        if let Some(b) = evaluate(sys, edges, st, extra, w) {
            rep.nonfinite_edge = Some(b);
            break;
        }
        let settled = !opts.current_test
            || currents_settled(sys, edges, tol, &st.vhat, w)
            || iter == 0 && opts.min_iter == 0;
        log::debug!(
            "  conv: step_small {last_step_small} settled {settled} residual_ok {}",
            residual_ok(tol, edges, w, &st.vhat)
        );
        if last_step_small
            && iter >= opts.min_iter
            && residual_ok(&rtol, edges, w, &st.vhat)
            && (settled || extra.is_empty() && relax(sys, edges, st, extra, &rtol, w))
        {
            rep.converged = true;
            break;
        }
        if iter == opts.max_iter {
            break;
        }
        if crate::op::progress::on_iteration(w) {
            break;
        }
        rep.iterations += 1;
        let wt = weights(tol, w);
        let (m0, wr, wri, wmm, wmi) = merit(tol, edges, &wt, &w.r, &w.v, &st.vhat);
        log::debug!("hybrid it {iter}: merit {m0:.3e} worst r {wr:.2e}@{wri} worst m {wmm:.2e}@{wmi} x={:?} vhat={:?} v={:?}", &st.x[..st.x.len().min(4)], &st.vhat[..st.vhat.len().min(4)], &w.v[..w.v.len().min(4)]);
        // Right-hand side: −(r + Σ_cc g·(v − v̂)) in edge-incidence form.
        let mut accepted = false;
        for attempt in 0..6 {
            if !(use_old_factor && attempt == 0) {
                if let Err(e) = factor(sys, extra, lambda, w) {
                    rep.linear_error = Some(e.to_string());
                    lambda = (lambda * 1e4).max(1e-9 * edges.g_ref);
                    continue;
                }
            }
            for k in 0..sys.nvar {
                w.dx[k] = -w.r[k];
            }
            for k in 0..w.v.len() {
                if edges.cc[k] {
                    let d = w.g[k] * (w.v[k] - st.vhat[k]);
                    if d != 0.0 {
                        cc_rhs(sys, k, d, &mut w.dx);
                    }
                }
            }
            if let Err(e) = w.lin.solve(&mut w.dx) {
                rep.linear_error = Some(e.to_string());
                lambda = (lambda * 1e4).max(1e-9 * edges.g_ref);
                use_old_factor = false;
                continue;
            }
            // Backtracking line search on the weighted residual. A chord
            // step (old factorisation) gets only the full step: when it does
            // not decrease the merit, a fresh Jacobian is cheaper than a
            // search along a direction that is often not a descent direction.
            let chord = use_old_factor && attempt == 0;
            let tiny = 1e-6 * (w.r.len() + w.v.len()) as f64;
            let mut t = 1.0;
            let mut best: Option<(f64, f64)> = None;
            let mut found = false;
            for _ in 0..if chord { 1 } else { 12 } {
                let m = trial(sys, edges, st, extra, &wt, t, w);
                log::debug!("   t={t:e} merit {m:.3e}");
                if m.is_finite() && (m <= (1.0 - 1e-4 * t) * m0 || m <= tiny) {
                    found = true;
                    break;
                }
                if m.is_finite() && best.is_none_or(|(_, bm)| m < bm) {
                    best = Some((t, m));
                }
                t *= 0.5;
            }
            if !found && !chord {
                if let Some((bt, bm)) = best {
                    if bm < m0 {
                        t = bt;
                        let _ = trial(sys, edges, st, extra, &wt, t, w);
                        found = true;
                    }
                }
            }
            if found {
                commit(sys, st, w);
                let step = step_small(tol, &st.x, &w.dx, t);
                last_step_small = step.0;
                let norm = step.1;
                // Chord steps only while they contract quickly.
                use_old_factor = reuse && t == 1.0 && norm < 0.25 * prev_norm;
                prev_norm = norm;
                if t == 1.0 {
                    lambda = (lambda * 0.01).max(tol.gmin.max(1e-300));
                }
                accepted = true;
                break;
            }
            if use_old_factor {
                use_old_factor = false;
                continue;
            }
            lambda = (lambda * 1e3).max(1e-9 * edges.g_ref);
        }
        if !accepted {
            break;
        }
    }
    rep.factorizations = w.lin.stats.factorizations - f0;
    fill_report(&mut rep, tol, edges, w, &st.vhat);
    rep
}

/// Adds a current-controlled edge's linearised current offset d = g·(v − v̂)
/// to the Newton right-hand side.
fn cc_rhs(sys: &System, k: usize, d: f64, rhs: &mut [f64]) {
    // The linearised CC current i + g(v − v̂) + g δv adds g(v − v̂) leaving a.
    let (va, vb) = sys.edge_vars(k);
    if let Some(a) = va {
        rhs[a] -= d;
    }
    if let Some(b) = vb {
        rhs[b] += d;
    }
}

/// Evaluates the merit at x + t·dx (trial buffers of `w`).
fn trial(
    sys: &System,
    edges: &Edges,
    st: &State,
    extra: &Extra,
    wt: &Weights,
    t: f64,
    w: &mut Work,
) -> f64 {
    trial_tensions(sys, &st.x, t, w);
    for k in 0..w.tv.len() {
        if edges.cc[k] {
            // Newton line in the current: i + t·g·(v + δv − v̂).
            let full = w.v[k] + sys.dtension(k, &w.dx);
            let il = w.i[k] + t * w.g[k] * (full - st.vhat[k]);
            match edges.inverse(k, il) {
                Some(x) if x.is_finite() => {
                    w.tvh[k] = x;
                    w.ti[k] = il;
                }
                _ => {
                    w.tvh[k] = w.tv[k];
                    w.ti[k] = edges.value(k, w.tv[k]);
                }
            }
        } else {
            w.tvh[k] = w.tv[k];
            w.ti[k] = edges.value(k, w.tv[k]);
        }
    }
    trial_residual(sys, extra, w);
    merit(&wt.tol, edges, wt, &w.rt, &w.tv, &w.tvh).0
}

/// Accepts the last trial point.
fn commit(sys: &System, st: &mut State, w: &Work) {
    st.x.copy_from_slice(&w.xt[..sys.nvar]);
    st.vhat.copy_from_slice(&w.tvh);
}
