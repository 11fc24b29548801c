//! Cocontent Newton for monotone networks: Newton on the convex total
//! cocontent Φ with an exact line search along the Newton direction, so
//! that every iteration decreases Φ and convergence is global (see the
//! [module overview](super)).

use super::converge::{currents_settled, fill_report, residual_ok};
use super::nodal::{trial_residual, trial_tensions};
use super::{evaluate, factor, Edges, Extra, Report, State, Tol, Work};
use crate::system::System;

/// Cocontent Newton (monotone networks): every edge evaluated at its node
/// tension; exact line search on Φ along the Newton direction. Stops when
/// converged in the consistent sense, when progress stalls, or after
/// `max_iter`. `st.vhat` is left consistent with `st.x`.
pub fn cocontent_newton(
    sys: &System,
    edges: &Edges,
    st: &mut State,
    extra: &Extra,
    tol: &Tol,
    max_iter: usize,
    w: &mut Work,
) -> Report {
    let mut rep = Report::default();
    let f0 = w.lin.stats.factorizations;
    let consistent = edges.consistent();
    let lambda = tol.gmin.max(1e-12 * edges.g_ref);
    let mut stall = 0;
    let mut moved_small = false;
    for it in 0..max_iter {
        if let Some(b) = evaluate(sys, &consistent, st, extra, w) {
            rep.nonfinite_edge = Some(b);
            break;
        }
        let settled = currents_settled(sys, &consistent, tol, &st.vhat, w);
        if it > 0 && moved_small && settled && residual_ok(tol, &consistent, w, &st.vhat) {
            rep.converged = true;
            break;
        }
        if crate::op::progress::on_iteration(w) {
            break;
        }
        rep.iterations += 1;
        for g in w.g.iter_mut() {
            if *g < 0.0 {
                *g = 0.0;
            }
        }
        if let Err(e) = factor(sys, extra, lambda, w) {
            rep.linear_error = Some(e.to_string());
            break;
        }
        for k in 0..sys.nvar {
            w.dx[k] = -w.r[k];
        }
        if let Err(e) = w.lin.solve(&mut w.dx) {
            rep.linear_error = Some(e.to_string());
            break;
        }
        let d0: f64 = w.r.iter().zip(&w.dx).map(|(a, b)| a * b).sum();
        if !(d0 < 0.0) {
            break;
        }
        // φ'(t) = r(x + tΔx)·Δx is non-decreasing; find its zero in (0, tmax].
        let dphi = |t: f64, w: &mut Work| -> f64 {
            trial_tensions(sys, &st.x, t, w);
            for k in 0..w.tv.len() {
                w.ti[k] = edges.value(k, w.tv[k]);
            }
            trial_residual(sys, extra, w);
            let s: f64 = w.rt.iter().zip(&w.dx).map(|(a, b)| a * b).sum();
            if s.is_finite() {
                s
            } else {
                f64::INFINITY
            }
        };
        let mut lo = (0.0, d0);
        let mut t = 1.0;
        let mut hi_v = dphi(t, w);
        let mut hi = (t, hi_v);
        // Extend while still descending (the Newton step can be short for
        // saturating edges).
        let mut ext = 0;
        while hi_v < 0.0 && ext < 6 {
            lo = hi;
            t *= 2.0;
            hi_v = dphi(t, w);
            hi = (t, hi_v);
            ext += 1;
        }
        let tstar = if hi_v <= 0.0 {
            hi.0
        } else {
            // Illinois regula falsi on [lo, hi].
            let (mut a, mut fa) = lo;
            let (mut b, mut fb) = hi;
            let mut side = 0;
            for _ in 0..30 {
                let c = if fb.is_finite() && fa.is_finite() && fb != fa {
                    b - fb * (b - a) / (fb - fa)
                } else {
                    0.5 * (a + b)
                };
                let c = if c > a && c < b { c } else { 0.5 * (a + b) };
                let fc = dphi(c, w);
                if fc > 0.0 {
                    b = c;
                    fb = fc;
                    if side == -1 {
                        fa *= 0.5;
                    }
                    side = -1;
                } else {
                    a = c;
                    fa = fc;
                    if side == 1 {
                        fb *= 0.5;
                    }
                    side = 1;
                }
                if (b - a) <= 1e-3 * b || fc.abs() <= 1e-3 * d0.abs() {
                    break;
                }
            }
            if a > 0.0 {
                a
            } else {
                0.5 * b
            }
        };
        let mut moved: f64 = 0.0;
        for k in 0..sys.nvar {
            let d = tstar * w.dx[k];
            moved = moved.max(d.abs() / (tol.vntol + tol.reltol * st.x[k].abs()));
            st.x[k] += d;
        }
        moved_small = moved <= 1.0;
        if moved < 1.0 {
            stall += 1;
            if stall >= 2 {
                break;
            }
        } else {
            stall = 0;
        }
    }
    let _ = evaluate(sys, &consistent, st, extra, w);
    rep.factorizations = w.lin.stats.factorizations - f0;
    fill_report(&mut rep, tol, &consistent, w, &st.vhat);
    rep
}
