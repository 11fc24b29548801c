//! The corrector (ngspice's niiter.c): each step solves the discretised
//! nodal equations with the hybrid Newton iteration (power-law edges in
//! current-controlled form) from the predictor, reusing the symbolic
//! factorisation; on monotone networks a failed run falls back to the
//! cocontent Newton iteration.

use super::bdf::Bdf;
use super::companion::FloatingCaps;
use super::sources::Sources;
use super::TranStats;
use crate::newton::{
    cocontent_newton, evaluate, hybrid, Edges, Extra, HybridOpts, Report, State, Tol, Work,
};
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
    /// The charge rate q̇ = C·ẋ + Q̇ per unknown (the discretised capacitor
    /// current) at the last accepted point, at the trapezoidal stage point
    /// of the step being tried, and at its end.
    rate: Vec<f64>,
    rate_stage: Vec<f64>,
    rate_new: Vec<f64>,
}

/// Which rate [`Corrector::capture_rate`] records.
#[derive(Debug, Clone, Copy)]
pub(super) enum RateAt {
    /// The trapezoidal stage point t + γh.
    Stage,
    /// The end of the step.
    End,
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
            rate: vec![0.0; n],
            rate_stage: vec![0.0; n],
            rate_new: vec![0.0; n],
        }
    }

    /// The capacitance of each unknown (0: an unknown without dynamics).
    pub(super) fn cap(&self) -> &[f64] {
        &self.cap
    }

    /// Sets the equations of the step of size `h` to `t_new` with formula
    /// `bdf` from the points `(tn, xn)` (newest) and `(tprev, xprev)` that
    /// it weighs: the capacitor currents cap/(hβ)·(x − a1·xₙ − a2·xₙ₋₁),
    /// the history of the offset charges, the companions of floating
    /// capacitors. Leaves the sources at `t_new`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn stamp(
        &mut self,
        sys: &mut System,
        sources: &Sources,
        caps: Option<&mut FloatingCaps>,
        (tn, xn): (f64, &[f64]),
        (tprev, xprev): (f64, &[f64]),
        bdf: &Bdf,
        h: f64,
        t_new: f64,
    ) {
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

    /// Sets the equations of TR-BDF2's trapezoidal stage of size `hg` from
    /// the accepted point `(tn, xn)` to `tg`: the capacitor currents
    /// 2/hg·(q − qₙ) − q̇ₙ with q = cap·x + Q(t) and q̇ₙ the rate at the
    /// accepted point ([`Corrector::accept_rate`]), the companions of
    /// floating capacitors. Leaves the sources at `tg`.
    pub(super) fn stamp_trap(
        &mut self,
        sys: &mut System,
        sources: &Sources,
        caps: Option<&mut FloatingCaps>,
        (tn, xn): (f64, &[f64]),
        hg: f64,
        tg: f64,
    ) {
        let c = 2.0 / hg;
        for k in 0..self.cap.len() {
            let d = self.cap[k] * c;
            self.extra.diag[k] = d;
            self.extra.rhs[k] = d * xn[k] + self.rate[k];
        }
        if sources.voltage {
            sources.offset_charge(sys, tn, &mut self.q_old);
            sources.offset_charge(sys, tg, &mut self.q_new);
            for k in 0..self.cap.len() {
                self.extra.rhs[k] += c * (self.q_old[k] - self.q_new[k]);
            }
        } else if sources.timed() {
            sources.set(sys, tg);
        }
        if let Some(caps) = caps {
            caps.update_trap(sys, sources, (tn, xn), hg, tg);
        }
    }

    /// Records the charge rate q̇ = −(network current) at the solution `x`
    /// of the stage just solved, as the rate at `at`: the discretised
    /// capacitor current cap·(formula) less the KCL residual `r` of the
    /// evaluation at `x` ([`Corrector::verify`] leaves it in `Work::r`).
    /// The two differ by the residual the Newton iteration leaves, within
    /// its tolerance; the network current is the one that keeps the
    /// trapezoidal stage L-stable in combination with the BDF2 stage (the
    /// formula's value carries that residual into the next step, where the
    /// trapezoidal rule does not damp it, and makes settled networks with
    /// finite-time edges jitter by 10⁻¹⁰ V). Both sum to zero over a
    /// floating network, so charge stays conserved.
    pub(super) fn capture_rate(&mut self, x: &[f64], r: &[f64], at: RateAt) {
        let out = match at {
            RateAt::Stage => &mut self.rate_stage,
            RateAt::End => &mut self.rate_new,
        };
        for (k, o) in out.iter_mut().enumerate() {
            *o = self.extra.diag[k] * x[k] - self.extra.rhs[k] - r[k];
        }
    }

    /// The step was accepted: its end rate becomes the next step's start
    /// rate.
    pub(super) fn accept_rate(&mut self) {
        std::mem::swap(&mut self.rate, &mut self.rate_new);
    }

    /// The charge rates q̇ per unknown at the step start, the trapezoidal
    /// stage point and the step end (after [`Corrector::capture_rate`]).
    pub(super) fn rates(&self) -> (&[f64], &[f64], &[f64]) {
        (&self.rate, &self.rate_stage, &self.rate_new)
    }

    /// Acceptance (issue 11): Kirchhoff's current law at every unknown of
    /// the discretised equations, recomputed at the state `st`,
    /// |Σ i| ≤ reltol·max|i| + abstol (+ the rounding floor), where the
    /// currents are the edge flows, the sources and the discretised
    /// capacitor current, and every current-controlled edge's branch
    /// equation |v − v̂| ≤ reltol·|v| + vntol. The Newton iteration stops
    /// on SPICE's Σ|i| scale, up to the node degree looser: this test is
    /// what accepts the state. Returns the worst ratio of a residual (or
    /// mismatch) to its tolerance (≤ 1 passes; NaN and non-finite currents
    /// give infinity) and the unknown where it is reached. An unknown
    /// stands for a node, or for a group of nodes tied by voltage
    /// sources, whose source currents close the KCL of the group's other
    /// nodes. Leaves the evaluation at `st` in `w`.
    pub(super) fn verify(
        &self,
        sys: &mut System,
        edges: &Edges,
        st: &mut State,
        tol: &Tol,
        w: &mut Work,
    ) -> (f64, Option<usize>) {
        let by_sum = sys.scale_by_sum;
        sys.scale_by_sum = false;
        let bad = evaluate(sys, edges, st, &self.extra, w);
        sys.scale_by_sum = by_sum;
        if bad.is_some() {
            return (f64::INFINITY, None);
        }
        let (mut worst, mut at) = (0.0f64, None);
        for (k, r) in w.r.iter().enumerate() {
            let q = r.abs() / (tol.abstol + tol.reltol * w.scale[k] + w.floor[k]);
            if !(q <= worst) {
                worst = if q.is_nan() { f64::INFINITY } else { q };
                at = Some(k);
                if q.is_nan() {
                    return (worst, at);
                }
            }
        }
        for k in 0..w.v.len() {
            if edges.cc[k] {
                let (v, vh) = (w.v[k], st.vhat[k]);
                let q = (v - vh).abs() / (tol.vntol + tol.reltol * v.abs().max(vh.abs()));
                if !(q <= worst) {
                    worst = if q.is_nan() { f64::INFINITY } else { q };
                }
            }
        }
        (worst, at)
    }

    /// Moves `st` to the predictor `xpred` of a second stage (the state
    /// saved by [`Corrector::begin`], the step start, is kept).
    pub(super) fn restart(&mut self, sys: &System, st: &mut State, xpred: &[f64]) {
        st.x.copy_from_slice(xpred);
        sys.potentials(&st.x, &mut self.ypred);
        sys.tensions(&self.ypred, &mut st.vhat);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linsys::LinSolver;

    /// Issue 11, transient acceptance: node `a` carries 10³ A in from a
    /// current source and 10³ A out through 1 mΩ, so the currents cancel.
    /// A backward-Euler step (h = 1 s, 1 F, from 1 V) has the solution
    /// x = 1 V; at x = 1 + 1.5·10⁻³ V the residual is 1001·δ ≈ 1.50 A. On
    /// SPICE's Σ|i| scale (≈ 2000 A) that is inside reltol·Σ|i| = 2 A, the
    /// test the Newton iteration stops on; on the max|i| scale (≈ 1000 A)
    /// it is 1.5 times the tolerance 1 A, and [`Corrector::verify`] rejects
    /// it. At the solution (to rounding) it passes. The margins (1.5 against
    /// 1 and 2) are far from the rounding level of the sums (~10⁻¹³ A).
    #[test]
    fn acceptance_rejects_a_state_passing_only_the_sum_scale() {
        let p = sncircuit_netlist::parse_str(
            "cancel.cir",
            "cancel\nI1 0 a 1000\nR1 a 0 1m\n.end\n",
            None,
        );
        let e = sncircuit_model::elaborate(&p);
        assert!(!e.has_errors(), "{:?}", e.diagnostics);
        let c = e.circuit.unwrap();
        let mut sys = System::new_transient(&c).unwrap();
        assert!(sys.scale_by_sum);
        let tol = Tol {
            reltol: 1e-3,
            abstol: 1e-12,
            vntol: 1e-6,
            gmin: 0.0,
            itl: 10,
        };
        let edges = Edges::new(&c, &tol);
        let lin = LinSolver::new(sys.pattern.clone(), Default::default()).unwrap();
        let mut w = Work::new(&sys, lin);
        let x0 = [1.0];
        let mut st = State {
            x: x0.to_vec(),
            vhat: vec![1.0],
        };
        let spec = super::super::TranSpec {
            tstart: 0.0,
            tstop: 1.0,
            tstep: 1.0,
            tmax: None,
            initial: vec![1.0],
            record: vec![0],
            every_step: false,
            steady: None,
        };
        let sources = Sources::new(&c, &spec);
        let mut corr = Corrector::new(&sys, &tol, &st, sources.voltage);
        let be = Bdf::new(1, 1.0, 0.0);
        let p0 = (0.0, &x0[..]);
        corr.stamp(&mut sys, &sources, None, p0, p0, &be, 1.0, 1.0);
        // The wrong state: passes the Σ|i| test.
        st.x[0] = 1.0 + 1.5e-3;
        assert!(evaluate(&sys, &edges, &mut st, &corr.extra, &mut w).is_none());
        let r = w.r[0].abs();
        assert!((r - 1.5015).abs() < 1e-9, "{r}");
        assert!(r <= tol.abstol + tol.reltol * w.scale[0] + w.floor[0]);
        let (q, at) = corr.verify(&mut sys, &edges, &mut st, &tol, &mut w);
        assert!((q - 1.5).abs() < 0.01 && at == Some(0), "{q} {at:?}");
        // The scale flag is restored for the Newton iteration.
        assert!(sys.scale_by_sum);
        // The solution passes.
        st.x[0] = 1.0;
        let (q, _) = corr.verify(&mut sys, &edges, &mut st, &tol, &mut w);
        assert!(q <= 1e-6, "{q}");
    }
}
