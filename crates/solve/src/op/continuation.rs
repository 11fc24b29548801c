//! Continuation in a source parameter p, the steps the sweeps of
//! [`crate::sweep`] are made of.
//!
//! - Natural-parameter steps: [`Dc::continue_to`] (tangent predictor) and
//!   [`Dc::continue_from`] (a polynomial predictor computed by the caller),
//!   both corrected by hybrid Newton that reuses the factorisation while it
//!   contracts.
//! - Pseudo-arclength steps in (x, p): the unit tangent of the solution
//!   curve ([`Dc::arc_tangent`]) and the corrector bordered by the arclength
//!   constraint ([`Dc::arc_correct`]).
//!
//! All of them rest on one linear solve, the parameter tangent
//! J·t = −∂F/∂p (`Dc::param_tangent`).

use super::Dc;
use crate::newton::{evaluate, factor, hybrid, Extra, HybridOpts, Report};
use crate::system::SweepParam;

/// A unit tangent (x, p) of the solution curve F(x, p) = 0.
#[derive(Debug, Clone)]
pub struct Tangent {
    /// The unknowns' component.
    pub x: Vec<f64>,
    /// The parameter's component.
    pub p: f64,
}

impl Tangent {
    /// The inner product with another tangent (the cosine of the angle
    /// between them).
    pub fn dot(&self, o: &Tangent) -> f64 {
        self.x.iter().zip(&o.x).map(|(a, b)| a * b).sum::<f64>() + self.p * o.p
    }
}

/// How current-controlled edges are evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Form {
    /// As built: current-controlled edges at their own evaluation tension
    /// v̂ (the hybrid Newton iteration's mixed form).
    Mixed,
    /// Every edge at its node tension: the consistent form F(x, p) that
    /// arclength continuation differentiates.
    VoltageControlled,
}

impl Dc {
    /// Switches how current-controlled edges are evaluated (the state is
    /// not resynchronised: call [`Dc::resync`] or restore a state next).
    pub fn set_form(&mut self, form: Form) {
        match form {
            Form::VoltageControlled => {
                if self.mixed_cc.is_none() {
                    self.mixed_cc = Some(self.edges.cc.clone());
                }
                self.edges.cc.iter_mut().for_each(|b| *b = false);
            }
            Form::Mixed => {
                if let Some(cc) = &self.mixed_cc {
                    self.edges.cc.copy_from_slice(cc);
                }
            }
        }
    }

    /// The parameter tangent: solves J·t = −∂F/∂p with the factorisation at
    /// hand and the slopes of the last evaluation. Leaves ∂y/∂p (the node
    /// potentials' direct dependence on p) in `self.dy`. False when the
    /// linear solve fails.
    fn param_tangent(&mut self, p: SweepParam, t: &mut [f64]) -> bool {
        self.sys.potentials_dparam(p, &mut self.dy);
        self.sys.residual_dparam(p, &self.work.g, &self.dy, t);
        for v in t.iter_mut() {
            *v = -*v;
        }
        self.work.lin.solve(t).is_ok()
    }

    /// A continuation step from a polynomial predictor: `x` and `i` are the
    /// unknowns and edge currents extrapolated from earlier points (free:
    /// no linear solve). Current-controlled edges start at v̂ = ψ⁻¹(i): their
    /// currents, not their tensions, are smooth in the parameter. The guess
    /// is used when its merit beats the last solution's; otherwise this is
    /// [`Dc::continue_to`] (tangent predictor).
    pub fn continue_from(
        &mut self,
        p: SweepParam,
        value: f64,
        x: &[f64],
        i: &[f64],
        max_iter: usize,
    ) -> Report {
        let p0 = self.sys.param(p);
        self.sys.set_param(p, value);
        if self.zero_is_exact() {
            self.sys.set_param(p, p0);
            return self.continue_to(p, value, max_iter);
        }
        let old = self.state.clone();
        let mo = self.merit_here();
        self.state.x.copy_from_slice(x);
        for k in 0..self.sys.nedges() {
            if self.edges.cc[k] {
                if let Some(vh) = self.edges.inverse(k, i[k]).filter(|v| v.is_finite()) {
                    self.state.vhat[k] = vh;
                }
            }
        }
        let mg = self.merit_here();
        log::debug!("extrapolated predictor: merit {mg:.3e} (last solution {mo:.3e})");
        if !(mg < mo) {
            self.state = old;
            self.sys.set_param(p, p0);
            return self.continue_to(p, value, max_iter);
        }
        self.polish(self.reuse_ok, max_iter)
    }

    /// Evaluates the current state on the DC equations (no homotopy terms);
    /// an edge whose current is not finite shows in the residual.
    fn evaluate_here(&mut self) {
        let _ = evaluate(
            &self.sys,
            &self.edges,
            &mut self.state,
            &Extra::default(),
            &mut self.work,
        );
    }

    /// Factors the Jacobian of the last evaluation (with gmin on the
    /// diagonal); false when it is singular.
    fn factor_here(&mut self) -> bool {
        factor(
            &self.sys,
            &Extra::default(),
            self.tol.gmin.max(1e-300),
            &mut self.work,
        )
        .is_ok()
    }

    /// The merit of the current state at the current parameter.
    fn merit_here(&mut self) -> f64 {
        crate::newton::merit_at(
            &self.sys,
            &self.edges,
            &mut self.state,
            &Extra::default(),
            &self.tol,
            &mut self.work,
        )
    }

    /// Hybrid Newton from a predicted state (continuation); remembers whether
    /// the factorisation is worth reusing at the next point.
    fn polish(&mut self, reuse: bool, max_iter: usize) -> Report {
        let r = hybrid(
            &self.sys,
            &self.edges,
            &mut self.state,
            &Extra::default(),
            &self.tol,
            HybridOpts {
                max_iter: max_iter.max(1),
                reuse,
                min_iter: 1,
                current_test: true,
            },
            &mut self.work,
        );
        self.reuse_ok = r.converged && r.iterations <= 3;
        r
    }

    /// Continuation step: from the current (converged) state, move the
    /// parameter to `value` with a tangent predictor and correct.
    pub fn continue_to(&mut self, p: SweepParam, value: f64, max_iter: usize) -> Report {
        let p0 = self.sys.param(p);
        self.sys.set_param(p, value);
        if self.zero_is_exact() {
            self.set_zero();
            let r = self.polish(false, max_iter);
            self.reuse_ok = false;
            return r;
        }
        self.sys.set_param(p, p0);
        let old = self.state.clone();
        let ok_tangent = self.tangent_predictor(p, value - p0);
        self.sys.set_param(p, value);
        // Keep the prediction only if it is a better start than the old state.
        if ok_tangent {
            let predicted = self.state.clone();
            let mp = self.merit_here();
            self.state = old.clone();
            let mo = self.merit_here();
            if mp <= mo {
                self.state = predicted;
            }
        }
        self.polish(ok_tangent, max_iter)
    }

    /// Moves the state by `dp` along the parameter tangent at the current
    /// parameter (current-controlled edges by their currents, through ψ⁻¹).
    /// Returns whether a tangent was available (a factorisation of the
    /// Jacobian at this state): at an exactly zero state (degenerate for
    /// power laws) there is none and the state is left as it is.
    fn tangent_predictor(&mut self, p: SweepParam, dp: f64) -> bool {
        let degenerate =
            self.state.x.iter().all(|v| *v == 0.0) && self.state.vhat.iter().all(|v| *v == 0.0);
        self.evaluate_here();
        let mut ok_tangent = !degenerate && self.work.is_factored() && self.reuse_ok;
        if !degenerate && !ok_tangent {
            ok_tangent = self.factor_here();
        }
        if ok_tangent && dp != 0.0 {
            let mut fp = vec![0.0; self.sys.nvar];
            if self.param_tangent(p, &mut fp) && fp.iter().all(|v| v.is_finite()) {
                let mut dv = vec![0.0; self.sys.nedges()];
                self.sys.tensions(&self.dy, &mut dv);
                for k in 0..self.sys.nedges() {
                    if self.edges.cc[k] {
                        let dvk = dv[k] + self.sys.dtension(k, &fp);
                        let i = self.work.i[k] + self.work.g[k] * dvk * dp;
                        if let Some(vh) = self.edges.inverse(k, i) {
                            self.state.vhat[k] = vh;
                        }
                    }
                }
                for k in 0..self.sys.nvar {
                    self.state.x[k] += dp * fp[k];
                }
            }
        }
        ok_tangent
    }

    /// The unit tangent of the solution curve at the current state,
    /// J·tx = −F_p, τ = (tx, 1)/‖(tx, 1)‖, oriented along `prev` (no
    /// reversal at a fold) or, for the first one, so that p moves in the
    /// direction `dir` (±1). Factors the Jacobian afresh; `None` when it is
    /// singular.
    pub fn arc_tangent(
        &mut self,
        p: SweepParam,
        prev: Option<&Tangent>,
        dir: f64,
    ) -> Option<Tangent> {
        self.evaluate_here();
        if !self.factor_here() {
            return None;
        }
        let mut fp = vec![0.0; self.sys.nvar];
        if !self.param_tangent(p, &mut fp) {
            return None;
        }
        let norm = (fp.iter().map(|v| v * v).sum::<f64>() + 1.0).sqrt();
        let mut t = Tangent {
            x: fp.iter().map(|v| v / norm).collect(),
            p: 1.0 / norm,
        };
        let sgn = match prev {
            Some(pt) => {
                if t.dot(pt) < 0.0 {
                    -1.0
                } else {
                    1.0
                }
            }
            None => dir,
        };
        t.x.iter_mut().for_each(|v| *v *= sgn);
        t.p *= sgn;
        Some(t)
    }

    /// One pseudo-arclength step of length `ds` from the converged point
    /// (`x0`, `p0`) along `tau`: the predictor, then Newton on F(x, p) = 0
    /// bordered by the constraint (x − x0)·τx + (p − p0)·τp = ds (at most
    /// 15 iterations). Returns the parameter reached when it converged
    /// (the state holds the point) and the iterations taken.
    pub fn arc_correct(
        &mut self,
        p: SweepParam,
        x0: &[f64],
        p0: f64,
        tau: &Tangent,
        ds: f64,
    ) -> (Option<f64>, usize) {
        let n = self.sys.nvar;
        for k in 0..n {
            self.state.x[k] = x0[k] + ds * tau.x[k];
        }
        let mut pp = p0 + ds * tau.p;
        self.sys.set_param(p, pp);
        let mut a = vec![0.0; n];
        let mut b = vec![0.0; n];
        let mut it = 0;
        for _ in 0..15 {
            it += 1;
            self.evaluate_here();
            let nres: f64 = self
                .state
                .x
                .iter()
                .zip(x0)
                .zip(&tau.x)
                .map(|((x, a), t)| (x - a) * t)
                .sum::<f64>()
                + (pp - p0) * tau.p
                - ds;
            if !self.factor_here() {
                break;
            }
            for (ak, rk) in a.iter_mut().zip(&self.work.r) {
                *ak = -rk;
            }
            if self.work.lin.solve(&mut a).is_err() || !self.param_tangent(p, &mut b) {
                break;
            }
            let ta: f64 = tau.x.iter().zip(&a).map(|(t, v)| t * v).sum();
            let tb: f64 = tau.x.iter().zip(&b).map(|(t, v)| t * v).sum();
            let den = tau.p + tb;
            if den.abs() < 1e-300 {
                break;
            }
            let dpv = (-nres - ta) / den;
            let mut small = dpv.abs() <= self.tol.reltol * pp.abs() + self.tol.vntol;
            for k in 0..n {
                let d = a[k] + b[k] * dpv;
                if d.abs() > self.tol.reltol * self.state.x[k].abs() + self.tol.vntol {
                    small = false;
                }
                self.state.x[k] += d;
            }
            pp += dpv;
            self.sys.set_param(p, pp);
            if small && self.residual_settled() {
                return (Some(pp), it);
            }
        }
        (None, it)
    }

    /// Evaluates the current state and tests every residual against
    /// abstol + reltol·(its scale) + its rounding floor.
    fn residual_settled(&mut self) -> bool {
        self.evaluate_here();
        self.work
            .r
            .iter()
            .zip(self.work.scale.iter().zip(&self.work.floor))
            .all(|(r, (s, f))| r.abs() <= self.tol.abstol + self.tol.reltol * s + f)
    }

    /// The sweep response at unknowns `x` and parameter `value` (the
    /// parameter stays set; the state's unknowns are left as they were).
    pub fn response_at(&mut self, p: SweepParam, mut x: Vec<f64>, value: f64) -> f64 {
        std::mem::swap(&mut self.state.x, &mut x);
        self.sys.set_param(p, value);
        self.evaluate_here();
        let r = self.response(p);
        std::mem::swap(&mut self.state.x, &mut x);
        r
    }
}
