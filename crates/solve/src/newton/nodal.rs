//! The nodal equations at an iterate: edge currents and slopes, the KCL
//! residual with the homotopy and integrator terms of [`Extra`], and the
//! factorisation of their Jacobian. Both Newton methods and the relaxation
//! evaluate through here.

use super::{Edges, Extra, State, Work};
use crate::linsys::LinError;
use crate::system::System;

/// Adds the terms of `extra` at unknowns x (node potentials y) to the
/// residual r and its scale.
fn add_extra(sys: &System, extra: &Extra, x: &[f64], y: &[f64], r: &mut [f64], scale: &mut [f64]) {
    if !extra.diag.is_empty() {
        for k in 0..sys.nvar {
            // The capacitor current C(x − history)/(hβ): its size, not that of
            // its two terms, sets the scale of the relative KCL test.
            let t = extra.diag[k] * x[k] - extra.rhs[k];
            r[k] += t;
            let fl = extra.floor_ratio * ((extra.diag[k] * x[k]).abs() + extra.rhs[k].abs());
            scale[k] = if sys.scale_by_sum {
                scale[k] + t.abs() + fl
            } else {
                scale[k].max(t.abs()) + fl
            };
        }
    }
    if extra.shunt != 0.0 {
        for (n, yn) in y.iter().enumerate() {
            if let Some(v) = sys.node_var[n] {
                let t = extra.shunt * yn;
                r[v as usize] += t;
                scale[v as usize] = if sys.scale_by_sum {
                    scale[v as usize] + t.abs()
                } else {
                    scale[v as usize].max(t.abs())
                };
            }
        }
    }
}

/// Evaluates every edge: VC edges at their node tension (and sets
/// v̂ = v), CC edges at v̂. Fills w.y, w.v, w.i, w.g and the residual.
/// Returns an edge whose current is not finite, if any.
pub fn evaluate(
    sys: &System,
    edges: &Edges,
    st: &mut State,
    extra: &Extra,
    w: &mut Work,
) -> Option<(usize, f64)> {
    sys.potentials(&st.x, &mut w.y);
    sys.tensions(&w.y, &mut w.v);
    let mut bad = None;
    for k in 0..w.v.len() {
        let at = if edges.cc[k] { st.vhat[k] } else { w.v[k] };
        if !edges.cc[k] {
            st.vhat[k] = at;
        }
        let (i, g) = edges.eval(k, at);
        if !i.is_finite() && bad.is_none() {
            bad = Some((k, at));
        }
        w.i[k] = i;
        w.g[k] = if g.is_finite() { g } else { 0.0 };
    }
    sys.residual(&w.i, &mut w.r, &mut w.scale);
    sys.rounding_floor(&w.i, &w.g, &edges.cc, &w.y, &mut w.floor);
    add_extra(sys, extra, &st.x, &w.y, &mut w.r, &mut w.scale);
    bad
}

/// Assembles and factors J + extra + λ·I. On success `w.lin` holds the
/// factorisation ([`Work::is_factored`]); on failure it holds none.
pub fn factor(sys: &System, extra: &Extra, lambda: f64, w: &mut Work) -> Result<(), LinError> {
    sys.stamp(&w.g, &mut w.values);
    let p = sys.pattern.clone();
    for k in 0..sys.nvar {
        let d = p.diag_slot(k);
        let mut add = lambda;
        if !extra.diag.is_empty() {
            add += extra.diag[k];
        }
        add += extra.shunt * sys.group_size[k];
        w.values[d] += add;
    }
    w.lin.factor(&w.values)
}

/// The line-search trial point x + t·dx into w.xt, with its potentials
/// (w.yt) and node tensions (w.tv). The caller sets the trial currents w.ti
/// and then calls [`trial_residual`].
pub(super) fn trial_tensions(sys: &System, x: &[f64], t: f64, w: &mut Work) {
    for k in 0..sys.nvar {
        w.xt[k] = x[k] + t * w.dx[k];
    }
    sys.potentials(&w.xt, &mut w.yt);
    sys.tensions(&w.yt, &mut w.tv);
}

/// The residual (w.rt) and its scale (w.st) at the trial point of
/// [`trial_tensions`] with the trial currents w.ti.
pub(super) fn trial_residual(sys: &System, extra: &Extra, w: &mut Work) {
    sys.residual(&w.ti, &mut w.rt, &mut w.st);
    add_extra(sys, extra, &w.xt, &w.yt, &mut w.rt, &mut w.st);
}
