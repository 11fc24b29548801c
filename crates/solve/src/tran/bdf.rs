//! Variable-step BDF coefficients and error constants (ngspice's
//! nicomcof.c, for Gear orders 1 and 2).

use super::history::History;

/// One step's integration formula x − a1·xₙ − a2·xₙ₋₁ = h·β·f(x), for the
/// step h and the step h1 before it: backward Euler (order 1) or BDF2 with
/// the variable-step coefficients (SPICE's Gear-2).
#[derive(Debug, Clone, Copy)]
pub(super) struct Bdf {
    pub order: usize,
    pub a1: f64,
    pub a2: f64,
    pub beta: f64,
}

impl Bdf {
    /// The coefficients of `order` (1 or 2) for step `h` after step `h1`.
    pub(super) fn new(order: usize, h: f64, h1: f64) -> Bdf {
        let (a1, a2, beta) = if order == 2 {
            let om = h / h1;
            (
                (1.0 + om).powi(2) / (1.0 + 2.0 * om),
                -om * om / (1.0 + 2.0 * om),
                (1.0 + om) / (1.0 + 2.0 * om),
            )
        } else {
            (1.0, 0.0, 1.0)
        };
        Bdf {
            order,
            a1,
            a2,
            beta,
        }
    }

    /// The history point that `a2` weighs: xₙ₋₁ for BDF2, xₙ for backward
    /// Euler (whose a2 is 0).
    pub(super) fn previous<'h>(&self, hist: &'h History) -> (f64, &'h [f64]) {
        hist.back(if self.order == 2 { 1 } else { 0 })
    }

    /// The error constants of the corrector and of the predictor through
    /// `order + 1` history points, for the steps h, h1 (and h2, the one
    /// before, when the history holds three points): the Milne device
    /// weighs the corrector–predictor difference by ec/(ec + ep).
    pub(super) fn error_constants(&self, h: f64, h1: f64, h2: Option<f64>) -> (f64, f64) {
        if self.order == 2 {
            let ec = h * h * (h + h1).powi(2) / (2.0 * h + h1);
            let ep = match h2 {
                Some(h2) => h * (h + h1) * (h + h1 + h2),
                None => 3.0 * ec,
            };
            (ec, ep)
        } else {
            // Backward Euler with a linear predictor.
            (h * h, h * (h + h1))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// At equal steps the variable-step BDF2 is the textbook
    /// x − 4/3·xₙ + 1/3·xₙ₋₁ = 2/3·h·f, and its coefficients sum to one
    /// (constants are integrated exactly) at any step ratio.
    #[test]
    fn bdf2_coefficients() {
        let b = Bdf::new(2, 0.1, 0.1);
        assert!((b.a1 - 4.0 / 3.0).abs() < 1e-15);
        assert!((b.a2 + 1.0 / 3.0).abs() < 1e-15);
        assert!((b.beta - 2.0 / 3.0).abs() < 1e-15);
        for om in [0.1, 0.5, 2.0, 7.0] {
            let b = Bdf::new(2, om, 1.0);
            assert!((b.a1 + b.a2 - 1.0).abs() < 1e-14, "{om}");
        }
        let e = Bdf::new(1, 0.3, 0.2);
        assert_eq!((e.a1, e.a2, e.beta), (1.0, 0.0, 1.0));
    }
}
