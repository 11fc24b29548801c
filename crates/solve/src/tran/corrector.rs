//! The corrector (ngspice's niiter.c): each step solves the discretised
//! nodal equations with the hybrid Newton iteration (power-law edges in
//! current-controlled form) from the predictor, reusing the symbolic
//! factorisation; on monotone networks a failed run falls back to the
//! cocontent Newton iteration.

use super::bdf::Bdf;
use super::companion::FloatingCaps;
use super::history::History;
use super::sources::Sources;
use super::TranStats;
use crate::newton::{cocontent_newton, hybrid, Edges, Extra, HybridOpts, Report, State, Tol, Work};
use crate::system::System;
use sncircuit_model::Circuit;

/// The corrector's equations and buffers: the integrator's terms of the
/// nodal equations, the offset charges of source-tied groups, and the
/// states kept to undo a rejected step or to restart from the predictor.
pub(super) struct Corrector {
    opts: HybridOpts,
    /// C per unknown (the system's capacitances).
    cap: Vec<f64>,
    /// cap·x/(hβ) on the diagonal, the history terms on the right.
    extra: Extra,
    /// Offset charges of the groups at tₙ, tₙ₋₁ and the new time.
    q_old: Vec<f64>,
    q_prv: Vec<f64>,
    q_new: Vec<f64>,
    /// The state before the step (restored when it is rejected).
    save: State,
    /// The predicted state (the cocontent fallback starts from it).
    predicted: State,
    /// Node potentials at the predictor.
    ypred: Vec<f64>,
}

impl Corrector {
    /// A corrector for `sys`, with the Newton limits of `tol`; `voltage`:
    /// some voltage source varies (the offset charges are needed).
    pub(super) fn new(sys: &System, tol: &Tol, st: &State, voltage: bool) -> Corrector {
        let n = sys.nvar;
        let q = if voltage { n } else { 0 };
        Corrector {
            opts: HybridOpts {
                max_iter: tol.itl.max(4),
                reuse: false,
                min_iter: 1,
                current_test: false,
            },
            cap: sys.cap.clone(),
            extra: Extra {
                diag: vec![0.0; n],
                rhs: vec![0.0; n],
                shunt: 0.0,
                floor_ratio: 1e-15 / tol.reltol,
            },
            q_old: vec![0.0; q],
            q_prv: vec![0.0; q],
            q_new: vec![0.0; q],
            save: st.clone(),
            predicted: st.clone(),
            ypred: vec![0.0; sys.nnodes],
        }
    }

    /// The capacitance of each unknown (0: an unknown without dynamics).
    pub(super) fn cap(&self) -> &[f64] {
        &self.cap
    }

    /// Sets the equations of the step of size `h` to `t_new` with formula
    /// `bdf`: the capacitor currents cap/(hβ)·(x − a1·xₙ − a2·xₙ₋₁), the
    /// history of the offset charges, the companions of floating
    /// capacitors. Leaves the sources at `t_new`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn stamp(
        &mut self,
        sys: &mut System,
        sources: &Sources,
        caps: Option<&mut FloatingCaps>,
        hist: &History,
        bdf: &Bdf,
        h: f64,
        t_new: f64,
    ) {
        let (tn, xn) = hist.back(0);
        let (tprev, xprev) = bdf.previous(hist);
        let (a1, a2, beta) = (bdf.a1, bdf.a2, bdf.beta);
        for k in 0..self.cap.len() {
            let d = self.cap[k] / (h * beta);
            self.extra.diag[k] = d;
            self.extra.rhs[k] = d * (a1 * xn[k] + a2 * xprev[k]);
        }
        if sources.voltage {
            // A group's charge is cap·x + Q(t): the history terms of the
            // offsets, and the offsets at the new time, join the right side.
            sources.offset_charge(sys, tn, &mut self.q_old);
            sources.offset_charge(sys, tprev, &mut self.q_prv);
            sources.offset_charge(sys, t_new, &mut self.q_new);
            for k in 0..self.cap.len() {
                self.extra.rhs[k] +=
                    (a1 * self.q_old[k] + a2 * self.q_prv[k] - self.q_new[k]) / (h * beta);
            }
        } else if sources.timed() {
            sources.set(sys, t_new);
        }
        if let Some(caps) = caps {
            caps.update(sys, sources, (tn, xn), (tprev, xprev), bdf, h, t_new);
        }
    }

    /// Keeps `st` (to undo the step) and moves it to the predictor `xpred`,
    /// with the evaluation tensions of current-controlled edges from the
    /// predicted potentials.
    pub(super) fn begin(&mut self, sys: &System, st: &mut State, xpred: &[f64]) {
        self.save.x.copy_from_slice(&st.x);
        self.save.vhat.copy_from_slice(&st.vhat);
        st.x.copy_from_slice(xpred);
        sys.potentials(&st.x, &mut self.ypred);
        sys.tensions(&self.ypred, &mut st.vhat);
    }

    /// Undoes the step: `st` as before [`Corrector::begin`].
    pub(super) fn restore(&mut self, st: &mut State) {
        std::mem::swap(st, &mut self.save);
    }

    /// Newton from the predictor in `st`; on monotone networks, when it
    /// fails, the cocontent iteration from the predictor and a polishing
    /// Newton run. Counts the iterations into `stats`.
    pub(super) fn solve(
        &mut self,
        sys: &System,
        edges: &Edges,
        st: &mut State,
        tol: &Tol,
        w: &mut Work,
        stats: &mut TranStats,
    ) -> Report {
        // Only the cocontent fallback below needs the predictor kept.
        if edges.all_monotone {
            self.predicted.x.copy_from_slice(&st.x);
            self.predicted.vhat.copy_from_slice(&st.vhat);
        }
        let mut r = hybrid(sys, edges, st, &self.extra, tol, self.opts, w);
        stats.newton_iterations += r.iterations;
        if !r.converged && edges.all_monotone {
            // On monotone networks the implicit step minimises the convex
            // Φ(x) + ‖x − history‖²_C/(2hβ): the cocontent Newton iteration
            // (exact line search) converges from the predictor; then polish.
            std::mem::swap(st, &mut self.predicted);
            let rc = cocontent_newton(sys, edges, st, &self.extra, tol, 30, w);
            stats.newton_iterations += rc.iterations;
            r = hybrid(sys, edges, st, &self.extra, tol, self.opts, w);
            stats.newton_iterations += r.iterations;
        }
        r
    }
}

/// What stopped the Newton iteration of a rejected step, found when it
/// failed (the slopes change afterwards) and named only when reported.
#[derive(Debug, Clone, Copy)]
pub(super) struct Blame {
    /// An edge whose current is not finite, with its tension.
    nonfinite: Option<(usize, f64)>,
    /// The edge with the largest current/tension mismatch.
    worst_edge: Option<usize>,
    /// The unknown with the largest KCL residual.
    worst_var: Option<usize>,
    /// The steepest edge at that unknown (largest |dψ/dv|) and its slope,
    /// when no worst edge is named.
    steepest: Option<(usize, f64)>,
    residual_abs: f64,
}

impl Blame {
    /// The blame for the failed run `r` whose last evaluation is in `w`.
    pub(super) fn of(sys: &System, r: &Report, w: &Work) -> Blame {
        let steepest = match (r.nonfinite_edge, r.worst_edge, r.worst_var) {
            (None, None, Some(v)) => {
                let at_v = |k: &usize| {
                    let (a, b) = sys.edge_vars(*k);
                    a == Some(v) || b == Some(v)
                };
                (0..sys.nedges().min(w.g.len()))
                    .filter(at_v)
                    .max_by(|&a, &b| w.g[a].abs().total_cmp(&w.g[b].abs()))
                    .map(|k| (k, w.g[k]))
            }
            _ => None,
        };
        Blame {
            nonfinite: r.nonfinite_edge,
            worst_edge: r.worst_edge,
            worst_var: r.worst_var,
            steepest,
            residual_abs: r.residual_abs,
        }
    }

    /// Names the culprit: an edge whose current is not finite, else the
    /// edge with the largest current/tension mismatch, and the node with
    /// the largest KCL residual with the steepest edge there.
    pub(super) fn render(&self, c: &Circuit, sys: &System) -> String {
        if let Some((k, v)) = self.nonfinite {
            return format!(
                "; edge `{}` is not finite at tension {v:.6e} V",
                c.edges[k].name
            );
        }
        let mut s = String::new();
        if let Some(k) = self.worst_edge {
            s += &format!("; worst edge `{}`", c.edges[k].name);
        }
        if let Some(v) = self.worst_var {
            if let Some(n) = (0..sys.nnodes).find(|&n| sys.node_var[n] == Some(v as u32)) {
                s += &format!("; worst node `{}`", c.nodes[n].name);
            }
            if let Some((k, g)) = self.steepest {
                s += &format!(
                    " (steepest edge there: `{}`, slope {:.3e} S)",
                    c.edges[k].name, g
                );
            }
        }
        s + &format!("; KCL residual {:.2e} A", self.residual_abs)
    }
}
