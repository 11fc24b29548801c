//! The predictor (ngspice's nipred.c): the polynomial through the last
//! order + 1 accepted points, extrapolated to the new time. Its weights sum
//! to one, so it conserves Σ C·x like the corrector.

use super::history::History;
use crate::interp::interpolate_by;

/// Lagrange extrapolation of the last `order + 1` points of the history (or
/// all it holds) to time `t`.
pub(super) fn predict(hist: &History, order: usize, t: f64, out: &mut [f64]) {
    let first = hist.len().saturating_sub(order + 1);
    interpolate_by(hist.len() - first, |j| hist.get(first + j), t, out);
}
