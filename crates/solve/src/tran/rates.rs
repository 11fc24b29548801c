//! The node rates ẏ at an accepted point, for every node (source-driven
//! ones included), from the formula of the step's last stage (BDF2 or
//! backward Euler): ẏ = (y − a1·y₁ − a2·y₂)/(hβ). At a converged state
//! C_i·ẏ_i is the discretised capacitor current of node i, the one the
//! corrector's equations balance; for TR-BDF2 it is also the history term
//! of the next trapezoidal stage.

use super::bdf::Bdf;
use super::sources::Sources;
use crate::system::System;

/// The last stage of an accepted step: its end point, the points its
/// formula weighs (newest first) and the formula with its step. Built in
/// the step loop at acceptance (see the comment at the stage solves in
/// `transient_observed`) for the per-step observer that needs the source
/// currents C·ẏ (`observe`).
#[derive(Clone, Copy)]
pub(super) struct LastStage<'a> {
    /// (t, x) at the end of the step.
    pub end: (f64, &'a [f64]),
    /// The point the formula's a1 weighs (the stage point or the last
    /// accepted point).
    pub newest: (f64, &'a [f64]),
    /// The point a2 weighs (unused by backward Euler).
    pub prev: (f64, &'a [f64]),
    pub bdf: Bdf,
    /// The stage's step.
    pub h: f64,
}

impl LastStage<'_> {
    /// Fills `out` (one per node) with ẏ at the end of the step; `scratch`
    /// (one per node) holds potentials at the history points. Leaves the
    /// sources at the end time.
    pub(super) fn node_rates(
        &self,
        sys: &mut System,
        sources: &Sources,
        scratch: &mut [f64],
        out: &mut [f64],
    ) {
        let hb = self.h * self.bdf.beta;
        let (t_end, x_end) = self.end;
        sources.set(sys, t_end);
        sys.potentials(x_end, out);
        let weighed = [(self.newest, self.bdf.a1), (self.prev, self.bdf.a2)];
        for &((t, x), a) in &weighed[..self.bdf.order] {
            sources.set(sys, t);
            sys.potentials(x, scratch);
            for (o, s) in out.iter_mut().zip(scratch.iter()) {
                *o -= a * s;
            }
        }
        sources.set(sys, t_end);
        out.iter_mut().for_each(|o| *o /= hb);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// y = e^(−t) at a node with a capacitor and y = 1 + t at a node
    /// driven by a source ramp: the BDF2 formula over the TR-BDF2 stage
    /// points (t, t + γh, t + h) gives ẏ at t + h to O(h²): with h = 10⁻²
    /// within 10⁻⁴ of −e^(−t−h) (the formula's error, h²·y‴/3 ≈ 3·10⁻⁵
    /// here), and the ramp's slope 1 exactly (to rounding, 10⁻¹⁰).
    #[test]
    fn rates_from_the_last_stage() {
        let p = sncircuit_netlist::parse_str(
            "r.cir",
            "r\nV1 b 0 PWL(0 1 10 11)\nR1 a b 1\n.tran 0.1 1\n.end\n",
            None,
        );
        let e = sncircuit_model::elaborate(&p);
        assert!(!e.has_errors(), "{:?}", e.diagnostics);
        let c = e.circuit.unwrap();
        let mut sys = System::new_transient(&c).unwrap();
        let spec = super::super::TranSpec {
            tstart: 0.0,
            tstop: 1.0,
            tstep: 0.1,
            tmax: None,
            initial: vec![0.0; c.nodes.len()],
            record: vec![],
            every_step: false,
            steady: None,
        };
        let sources = Sources::new(&c, &spec);
        let a = c.nodes.iter().position(|n| n.name == "a").unwrap();
        let b = c.nodes.iter().position(|n| n.name == "b").unwrap();
        let va = sys.node_var[a].unwrap() as usize;
        let (t, h) = (0.3, 1e-2);
        let tg = t + super::super::trbdf2::GAMMA * h;
        let x = |t: f64| {
            let mut x = vec![0.0; sys.nvar];
            x[va] = (-t).exp();
            x
        };
        let (xn, xg, x1) = (x(t), x(tg), x(t + h));
        let stage = LastStage {
            end: (t + h, &x1),
            newest: (tg, &xg),
            prev: (t, &xn),
            bdf: super::super::trbdf2::second_stage(h),
            h: (1.0 - super::super::trbdf2::GAMMA) * h,
        };
        let n = c.nodes.len();
        let (mut scratch, mut out) = (vec![0.0; n], vec![0.0; n]);
        stage.node_rates(&mut sys, &sources, &mut scratch, &mut out);
        assert!((out[a] + (-(t + h)).exp()).abs() < 1e-4, "{}", out[a]);
        assert!((out[b] - 1.0).abs() < 1e-10, "{}", out[b]);
    }
}
