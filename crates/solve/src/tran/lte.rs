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

/// TR-BDF2's estimate (Bank et al.; Hosea & Shampine's filtering for stiff
/// problems): per unknown, the divided difference of the charge rates at
/// t, t + γh, t + h ([`super::trbdf2::error_estimate`]), in charge, turned
/// into volts by (C + dh·J)⁻¹ with dh = γh/2 — the iteration matrix of both
/// stages, whose factorisation the last Newton run left in `lin` — instead
/// of C⁻¹. On smooth, non-stiff components the two agree to O(h); on stiff
/// ones the raw divided difference of the rates is dominated by their fast,
/// already damped transients and overestimates the error by orders of
/// magnitude (it also keeps the estimate from blowing up where a power law
/// with α < 1 crosses zero and its slope is unbounded). Held against the
/// same `trtol·(reltol·|x| + vntol)` as the Milne device. `est`: scratch,
/// one per unknown. When the solve fails the raw C⁻¹ estimate is used.
#[allow(clippy::too_many_arguments)]
pub(super) fn estimate_trbdf2(
    h: f64,
    (r0, rg, r1): (&[f64], &[f64], &[f64]),
    cap: &[f64],
    x: &[f64],
    xn: &[f64],
    tol: &Tol,
    trtol: f64,
    lin: &mut crate::linsys::LinSolver,
    est: &mut [f64],
) -> Lte {
    let dh = 0.5 * super::trbdf2::GAMMA * h;
    for k in 0..x.len() {
        // C·(error in volts)/dh: the right side whose solve with
        // (C/dh + J) gives the filtered error.
        est[k] = super::trbdf2::error_estimate(h, r0[k], rg[k], r1[k]) / dh;
    }
    let filtered = lin.solve(est).is_ok() && est.iter().all(|e| e.is_finite());
    let (mut q, mut var) = (0.0f64, 0usize);
    for k in 0..x.len() {
        if cap[k] == 0.0 {
            continue;
        }
        let lte = if filtered {
            est[k].abs()
        } else {
            super::trbdf2::error_estimate(h, r0[k], rg[k], r1[k]).abs() / cap[k]
        };
        let tolk = tol.reltol * x[k].abs().max(xn[k].abs()) + tol.vntol;
        let qq = lte / (trtol * tolk);
        // Written as !(≤) so that a NaN estimate rejects the step.
        if !(qq <= q) {
            q = if qq.is_nan() { f64::INFINITY } else { qq };
            var = k;
        }
    }
    Lte { q, var }
}
