//! Lagrange interpolation through a few points of a vector-valued curve:
//! the transient's predictor and output sampler, and the sweep's
//! extrapolation of the unknowns along the parameter, share it.

/// Lagrange interpolation through the points `point(0..n)` (each a time and
/// the values there), evaluated at `t` into `out`. Takes the points by index
/// so that callers holding them in a ring or in parallel arrays need not
/// build a slice of pairs.
pub(crate) fn interpolate_by<'a>(
    n: usize,
    point: impl Fn(usize) -> (f64, &'a [f64]),
    t: f64,
    out: &mut [f64],
) {
    out.iter_mut().for_each(|v| *v = 0.0);
    for j in 0..n {
        let (tj, xj) = point(j);
        let mut l = 1.0;
        for m in 0..n {
            if m != j {
                let tm = point(m).0;
                l *= (t - tm) / (tj - tm);
            }
        }
        for (o, x) in out.iter_mut().zip(xj.iter()) {
            *o += l * x;
        }
    }
}

/// Lagrange interpolation through the given points.
pub(crate) fn interpolate(pts: &[(f64, &[f64])], t: f64, out: &mut [f64]) {
    interpolate_by(pts.len(), |j| pts[j], t, out);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Through three points of a quadratic the interpolant is the quadratic
    /// itself, between and beyond the points.
    #[test]
    fn reproduces_a_quadratic() {
        let f = |t: f64| [1.0 + 2.0 * t - 0.5 * t * t, -3.0 * t * t];
        let (a, b, c) = (f(0.0), f(0.7), f(1.5));
        let pts: [(f64, &[f64]); 3] = [(0.0, &a), (0.7, &b), (1.5, &c)];
        for t in [0.2, 1.0, 2.5] {
            let mut out = [0.0; 2];
            interpolate(&pts, t, &mut out);
            let want = f(t);
            assert!((out[0] - want[0]).abs() < 1e-12 && (out[1] - want[1]).abs() < 1e-12);
        }
    }
}
