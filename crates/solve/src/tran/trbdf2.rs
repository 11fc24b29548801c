//! TR-BDF2 (Bank et al. 1985; Hosea & Shampine 1996) with γ = 2 − √2: a
//! trapezoidal stage from t to t + γh, then the variable-step BDF2 over
//! (t, t + γh, t + h). With this γ both stages have the same
//! iteration-matrix coefficient, γh/2 = (1 − γ)h·β₂ (β₂ the BDF2 β for the
//! step ratio (1 − γ)/γ); the scheme is one-step and L-stable, and its local
//! error is k·h³·y‴ with k = (−3γ² + 4γ − 2)/(12(2 − γ)) ≈ −0.0404, half
//! the trapezoidal rule's 1/12 and a fifth of BDF2's 2/9.
//!
//! The trapezoidal stage needs the charge rate q̇ = C·ẏ at the step start:
//! the network current −F at the accepted state of the last stage (its
//! formula (q − a1·q₁ − a2·q₂)/(hβ) less the KCL residual left by Newton);
//! the integrator carries it from step to step
//! ([`super::corrector::Corrector::rates`]).

use super::bdf::Bdf;

/// γ = 2 − √2.
pub(super) const GAMMA: f64 = 2.0 - std::f64::consts::SQRT_2;

/// The local error constant k = (−3γ² + 4γ − 2)/(12(2 − γ)): the error of
/// one step is k·h³·y‴ + O(h⁴).
pub(super) const ERROR_CONSTANT: f64 =
    (-3.0 * GAMMA * GAMMA + 4.0 * GAMMA - 2.0) / (12.0 * (2.0 - GAMMA));

/// The BDF2 formula of the second stage of a step of size `h`: step
/// (1 − γ)h after the stage step γh.
pub(super) fn second_stage(h: f64) -> Bdf {
    Bdf::new(2, (1.0 - GAMMA) * h, GAMMA * h)
}

/// The local truncation-error estimate of a step of size `h` from the
/// rates at its three points (t, t + γh, t + h), per unit of the rates:
/// 2k·h·(q̇ₙ/γ − q̇_γ/(γ(1 − γ)) + q̇ₙ₊₁/(1 − γ)), which is
/// 2k·h³·q̇[tₙ, t_γ, tₙ₊₁] (the second divided difference of q̇ is q⃛/2),
/// i.e. k·h³·q⃛ to leading order (Bank et al.'s estimate).
#[inline]
pub(super) fn error_estimate(h: f64, rate_n: f64, rate_g: f64, rate_new: f64) -> f64 {
    2.0 * ERROR_CONSTANT
        * h
        * (rate_n / GAMMA - rate_g / (GAMMA * (1.0 - GAMMA)) + rate_new / (1.0 - GAMMA))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Both stages share the iteration matrix: γh/2 = (1 − γ)h·β₂.
    #[test]
    fn stages_share_the_iteration_matrix() {
        let h = 0.37;
        let b = second_stage(h);
        assert!(((1.0 - GAMMA) * h * b.beta - GAMMA * h / 2.0).abs() < 1e-15);
        assert!((ERROR_CONSTANT + 0.040440).abs() < 1e-6, "{ERROR_CONSTANT}");
    }

    /// One TR-BDF2 step of y' = λy from y = 1, solved in closed form, and
    /// its estimate: the estimate is within a factor 2 of the true local
    /// error e^(λh) − y₁ for small h (it is asymptotically exact: the ratio
    /// tends to 1 as h → 0; the test allows the factor the step-size rule
    /// can tolerate), and the error falls as h³.
    #[test]
    fn estimate_matches_the_local_error_on_exponential_decay() {
        let lambda = -1.0f64;
        let mut last: Option<f64> = None;
        for h in [0.2, 0.1, 0.05, 0.025] {
            // Trapezoidal stage: yg = (1 + λγh/2)/(1 − λγh/2).
            let d = GAMMA * h / 2.0;
            let yg = (1.0 + lambda * d) / (1.0 - lambda * d);
            // BDF2 stage: y1 − a1·yg − a2·y0 = (1 − γ)h·β·λ·y1.
            let b = second_stage(h);
            let hb = (1.0 - GAMMA) * h * b.beta;
            let y1 = (b.a1 * yg + b.a2) / (1.0 - hb * lambda);
            let truth = (lambda * h).exp() - y1;
            // The rates: y' = λy at the three points (the stage formulas
            // give the same values at a converged state).
            let rate_g = (yg - 1.0) / d - lambda;
            let rate_new = (y1 - b.a1 * yg - b.a2) / hb;
            assert!((rate_g - lambda * yg).abs() < 1e-12);
            assert!((rate_new - lambda * y1).abs() < 1e-12);
            let est = error_estimate(h, lambda, rate_g, rate_new);
            let ratio = est / truth;
            assert!((0.5..2.0).contains(&ratio), "h = {h}: {est:e} vs {truth:e}");
            if h <= 0.05 {
                assert!((ratio - 1.0).abs() < 0.1, "h = {h}: ratio {ratio}");
            }
            if let Some(prev) = last {
                let order = (prev / truth.abs()).log2();
                assert!((order - 3.0).abs() < 0.2, "h = {h}: order {order}");
            }
            last = Some(truth.abs());
        }
    }
}
