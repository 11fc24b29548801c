//! The local truncation-error estimate (ngspice's cktterr.c, by the Milne
//! device): the difference between the polynomial predictor and the
//! corrector, scaled by the ratio of their error constants for the actual
//! step sizes, against `trtol·(reltol·|x| + vntol)` per unknown.

use super::bdf::Bdf;
use super::history::History;
use crate::newton::Tol;

/// The largest ratio of the error estimate to its tolerance, and where.
#[derive(Debug, Clone, Copy)]
pub(super) struct Lte {
    /// max over unknowns of estimate / (trtol·tolerance): the step passes
    /// at q ≤ 1.
    pub q: f64,
    /// The unknown where q is reached.
    pub var: usize,
}

/// The inputs of one estimate: the step's formula and size, the history
/// before it, and whether it is the first step after a waveform corner.
pub(super) struct Step<'a> {
    pub bdf: &'a Bdf,
    pub h: f64,
    pub hist: &'a History,
    pub after_break: bool,
}

/// SPICE's trtol (default 7) is "the factor by which SPICE overestimates
/// the actual truncation error": the step is chosen so that the estimate
/// stays below trtol·tol. Applied to the Milne estimate, which is the error
/// itself, the same bound gives ngspice's accuracy at equal tolerances
/// (docs/benchmarks.md: errors measured side by side).
pub(super) fn estimate(
    step: &Step<'_>,
    cap: &[f64],
    x: &[f64],
    xpred: &[f64],
    tol: &Tol,
    trtol: f64,
) -> Lte {
    let (h, hist) = (step.h, step.hist);
    let (ec, ep) = step.bdf.error_constants(h, hist.h1(), hist.h2());
    // Right after a corner the history's ẍ is not the new one: the
    // Milne ratio would dilute the new curvature over the old step.
    // The corrector–predictor difference is then h·(ẋ(t+) − ẋ(t−)) +
    // O(h²ẍ), an upper estimate of the backward-Euler error h²ẍ/2.
    let ratio = if step.after_break {
        1.0
    } else {
        ec / (ec + ep)
    };
    let xn = hist.back(0).1;
    let (mut q, mut var) = (0.0f64, 0usize);
    for k in 0..x.len() {
        if cap[k] == 0.0 {
            continue;
        }
        let lte = ratio * (x[k] - xpred[k]).abs();
        let tolk = tol.reltol * x[k].abs().max(xn[k].abs()) + tol.vntol;
        let qq = lte / (trtol * tolk);
        if qq > q {
            q = qq;
            var = k;
        }
    }
    Lte { q, var }
}
