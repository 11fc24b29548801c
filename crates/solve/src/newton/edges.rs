//! Edge kernels: ψ, ψ', ψ⁻¹ and the cocontent G of every edge, with the
//! treatment each edge gets in the Newton iterations (voltage- or
//! current-controlled, monotone, slope cap near zero tension).
//!
//! Power laws, which generated networks are made of, are evaluated inline
//! from their (w, α); every other family goes through its [`EdgeFn`]. The
//! choice is made once per edge in [`Edges::new`] ([`Kernel`]) and read by
//! one dispatcher, [`Edges::dispatch`]. A new edge family needs nothing here
//! unless it wants an inlined fast path of its own: add a [`Kernel`]
//! variant and its arm in `dispatch`.

use super::Tol;
use crate::system::System;
use sncircuit_model::family::power::Power;
use sncircuit_model::{Circuit, EdgeFn};

/// How an edge's ψ is evaluated.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kernel {
    /// w·sgn(v)|v|^α, evaluated inline ([`Power`]'s kernels).
    Power { w: f64, alpha: f64 },
    /// Through the edge's [`EdgeFn`] in [`Edges::funcs`].
    Family,
}

impl Kernel {
    fn of(f: &EdgeFn) -> Kernel {
        match f.power_law() {
            Some((w, alpha)) => Kernel::Power { w, alpha },
            None => Kernel::Family,
        }
    }
}

/// The circuit's edge functions with their treatment.
#[derive(Debug, Clone)]
pub struct Edges {
    /// Edge k's function. An entry may be replaced (transient companions of
    /// floating capacitors are) only where it is not a power law: power
    /// laws are evaluated from the (w, α) read in [`Edges::new`].
    pub funcs: Vec<EdgeFn>,
    /// Current-controlled treatment (unbounded slope and an inverse).
    pub cc: Vec<bool>,
    /// Whether every edge is monotone (cocontent Newton applies).
    pub all_monotone: bool,
    /// Per edge: monotone (nodal relaxation applies at its ends).
    pub(super) monotone: Vec<bool>,
    /// Tension below which unbounded slopes are capped.
    pub vfloor: f64,
    /// A typical conductance (for regularisation scales).
    pub g_ref: f64,
    /// Per edge: how ψ is evaluated.
    kernel: Vec<Kernel>,
    /// Per edge: the slope is unbounded somewhere (capped near vfloor).
    singular: Vec<bool>,
}

impl Edges {
    /// Reads the edges of `c`; `tol.vntol` sets the slope cap's tension.
    pub fn new(c: &Circuit, tol: &Tol) -> Edges {
        let funcs: Vec<EdgeFn> = c.edges.iter().map(|e| e.func.clone()).collect();
        let cc: Vec<bool> = funcs
            .iter()
            .map(|f| !f.traits().singular_slope.is_empty() && f.inverse(f.eval(1.0)).is_some())
            .collect();
        let all_monotone = funcs.iter().all(|f| f.traits().monotone);
        let mut slopes: Vec<f64> = funcs
            .iter()
            .map(|f| {
                let (y, _) = f.eval_slope(1.0);
                y.abs()
            })
            .filter(|s| s.is_finite() && *s > 0.0)
            .collect();
        slopes.sort_by(f64::total_cmp);
        let g_ref = slopes.get(slopes.len() / 2).copied().unwrap_or(1.0);
        Edges {
            cc,
            all_monotone,
            monotone: funcs.iter().map(|f| f.traits().monotone).collect(),
            // 10⁻⁶·vntol: small enough that the capped slope does not slow
            // Newton on edges whose tension settles near 10⁻¹² V (a cap at
            // 10⁻³·vntol cost 2× the iterations on 3·10⁴-node sweeps), large
            // enough to keep the Jacobian's conductances within ~10¹⁰ of
            // each other for α ≥ 0.2.
            vfloor: (1e-6 * tol.vntol).max(1e-300),
            g_ref,
            kernel: funcs.iter().map(Kernel::of).collect(),
            singular: funcs
                .iter()
                .map(|f| !f.traits().singular_slope.is_empty())
                .collect(),
            funcs,
        }
    }

    /// At DC, an edge whose two ends are held at a fixed difference by
    /// voltage sources (an edge in parallel with a source, such as an
    /// attacker edge between an Algorithm 1 sweep's terminals) contributes a
    /// constant to KCL and a constant to the total cocontent: it does not
    /// spoil the uniqueness of the operating point nor the convexity the
    /// cocontent Newton iteration relies on. Counts such edges as monotone.
    pub fn fixed_tension_is_monotone(&mut self, sys: &System) {
        for k in 0..self.monotone.len() {
            let (a, b) = sys.edge_vars(k);
            if a == b {
                self.monotone[k] = true;
            }
        }
        self.all_monotone = self.monotone.iter().all(|m| *m);
    }

    /// The same edges, all in the voltage-controlled (consistent) form.
    pub(super) fn consistent(&self) -> Edges {
        Edges {
            cc: vec![false; self.cc.len()],
            ..self.clone()
        }
    }

    /// The one dispatch on edge k's kernel: `power(w, α)` for an inlined
    /// power law, `family(f)` with its function otherwise.
    #[inline(always)]
    fn dispatch<R>(
        &self,
        k: usize,
        power: impl FnOnce(f64, f64) -> R,
        family: impl FnOnce(&EdgeFn) -> R,
    ) -> R {
        match self.kernel[k] {
            Kernel::Power { w, alpha } => power(w, alpha),
            Kernel::Family => family(&self.funcs[k]),
        }
    }

    /// (ψ(v), ψ'(v)) of edge k.
    #[inline]
    fn eval_slope(&self, k: usize, v: f64) -> (f64, f64) {
        self.dispatch(
            k,
            |w, a| Power::kernel_eval_slope(w, a, v),
            |f| f.eval_slope(v),
        )
    }

    /// ψ(v) of edge k.
    #[inline]
    pub fn value(&self, k: usize, v: f64) -> f64 {
        self.dispatch(k, |w, a| Power::kernel_eval(w, a, v), |f| f.eval(v))
    }

    /// ψ⁻¹(i) of edge k, where it exists.
    #[inline]
    pub fn inverse(&self, k: usize, i: f64) -> Option<f64> {
        self.dispatch(k, |w, a| Power::kernel_inverse(w, a, i), |f| f.inverse(i))
    }

    /// The cocontent G(v) of edge k.
    #[inline]
    pub fn cocontent(&self, k: usize, v: f64) -> f64 {
        self.dispatch(
            k,
            |w, a| Power::kernel_cocontent(w, a, v),
            |f| f.cocontent(v),
        )
    }

    /// Current and a finite slope at tension v: unbounded slopes are replaced
    /// by the slope at ±vfloor when |v| < vfloor.
    #[inline]
    pub fn eval(&self, k: usize, v: f64) -> (f64, f64) {
        let (i, g) = self.eval_slope(k, v);
        if g.is_finite() && (v.abs() >= self.vfloor || !self.singular[k]) {
            return (i, g);
        }
        let s = if v < 0.0 { -self.vfloor } else { self.vfloor };
        let (_, gc) = self.eval_slope(k, s);
        (i, if gc.is_finite() { gc } else { 0.0 })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn edges(src: &str) -> Edges {
        let p = sncircuit_netlist::parse_str("t.cir", src, None);
        let c = sncircuit_model::elaborate(&p).circuit.unwrap();
        Edges::new(&c, &Tol::dc(&c.options))
    }

    /// The inlined power-law kernel and the family's own evaluation agree
    /// bit for bit, and a non-power-law edge goes through its function.
    #[test]
    fn power_kernel_matches_its_family() {
        let e = edges("t\n.model p power(w=3 alpha=0.3)\nR1 a 0 2\nR2 a b p\nV1 b 0 1\n");
        assert_eq!(e.kernel[0], Kernel::Family);
        assert!(matches!(e.kernel[1], Kernel::Power { .. }));
        for k in 0..2 {
            let f = &e.funcs[k];
            for v in [-2.5, -1e-13, 0.0, 1e-13, 0.7, 4.0] {
                assert_eq!(e.value(k, v).to_bits(), f.eval(v).to_bits());
                let (i, g) = e.eval_slope(k, v);
                let (fi, fg) = f.eval_slope(v);
                assert_eq!((i.to_bits(), g.to_bits()), (fi.to_bits(), fg.to_bits()));
                assert_eq!(e.cocontent(k, v).to_bits(), f.cocontent(v).to_bits());
                assert_eq!(e.inverse(k, v), f.inverse(v));
            }
        }
        // The capped slope is finite at zero tension on the power law.
        let (i, g) = e.eval(1, 0.0);
        assert_eq!(i, 0.0);
        assert!(g.is_finite() && g > 0.0);
        assert!(e.cc[1] && !e.cc[0]);
    }
}
