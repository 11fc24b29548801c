//! The per-accepted-step hook of a transient: each accepted point with the
//! node potentials and the integrator's own node rates ẏ, for outputs that
//! must be consistent with the step taken (branch currents, `.meas` on the
//! accepted points as ngspice evaluates them).
//!
//! The rates are the discretised ones of the step's formula,
//! ẏ_{n+1} = (y_{n+1} − a1·yₙ − a2·yₙ₋₁)/(h·β), applied to every node
//! potential (source-driven nodes too), exactly what the corrector used for
//! the capacitor currents C·ẏ.

use super::bdf::Bdf;
use super::history::History;
use super::sources::Sources;
use crate::system::System;

/// One accepted point of a transient, as handed to a [`StepObserver`].
#[derive(Debug, Clone, Copy)]
pub struct Step<'a> {
    /// The accepted time (s).
    pub time: f64,
    /// Every node's potential at `time` (V), `Circuit::nodes` order.
    pub potentials: &'a [f64],
    /// Every node's rate ẏ at `time` (V/s): the step's discretised
    /// derivative (zero at the initial point, which is at rest or given).
    pub rates: &'a [f64],
    /// Every current source's value at `time` (A), `Circuit::isources`
    /// order.
    pub isources: &'a [f64],
}

/// Called at the initial point and at every accepted step, in time order,
/// before the output samples that step yields.
pub type StepObserver<'o> = &'o mut dyn FnMut(Step<'_>);

/// Scratch for the rates (allocated once per run).
pub(super) struct Rates {
    yn: Vec<f64>,
    yp: Vec<f64>,
    pub rates: Vec<f64>,
}

impl Rates {
    pub(super) fn new(nnodes: usize) -> Rates {
        Rates {
            yn: vec![0.0; nnodes],
            yp: vec![0.0; nnodes],
            rates: vec![0.0; nnodes],
        }
    }

    /// ẏ at the step of size `h` to `t_new` (potentials `y_new`) taken with
    /// `bdf` from the points of `hist`; leaves the sources at `t_new`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn compute(
        &mut self,
        sys: &mut System,
        sources: &Sources,
        hist: &History,
        bdf: &Bdf,
        h: f64,
        t_new: f64,
        y_new: &[f64],
    ) {
        let (tn, xn) = hist.back(0);
        let (tp, xp) = bdf.previous(hist);
        sources.set(sys, tn);
        sys.potentials(xn, &mut self.yn);
        sources.set(sys, tp);
        sys.potentials(xp, &mut self.yp);
        sources.set(sys, t_new);
        let d = 1.0 / (h * bdf.beta);
        for (((r, y), yn), yp) in self.rates.iter_mut().zip(y_new).zip(&self.yn).zip(&self.yp) {
            *r = (y - bdf.a1 * yn - bdf.a2 * yp) * d;
        }
    }
}
