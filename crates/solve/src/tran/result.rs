//! What a transient returns, and the checks read from it: how the run
//! ended, its counters, steady state and the conservation of charge.

use sncircuit_model::Circuit;

/// How the run ended.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum Stop {
    Completed,
    /// ‖ẏ‖∞ fell below the steady-state tolerance at this time.
    SteadyState {
        time: f64,
    },
    /// A potential exceeded the divergence bound.
    Diverged {
        time: f64,
        nodes: Vec<usize>,
    },
    /// The observer of [`super::transient_observed`] asked to stop (Ctrl-C).
    Interrupted {
        time: f64,
    },
}

/// Counters of a run.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TranStats {
    pub accepted: usize,
    pub rejected: usize,
    pub newton_iterations: usize,
    pub factorizations: usize,
    pub smallest_step: f64,
    pub largest_step: f64,
}

impl TranStats {
    pub(super) fn new() -> TranStats {
        TranStats {
            accepted: 0,
            rejected: 0,
            newton_iterations: 0,
            factorizations: 0,
            smallest_step: f64::INFINITY,
            largest_step: 0.0,
        }
    }
}

/// A finished transient.
#[derive(Debug, Clone)]
pub struct TranResult {
    pub times: Vec<f64>,
    /// Recorded potentials, one row per time.
    pub rows: Vec<Vec<f64>>,
    pub final_time: f64,
    pub final_potentials: Vec<f64>,
    /// max |ẏ| at the end (difference quotient over the last accepted steps).
    pub final_rate: f64,
    pub stop: Stop,
    pub stats: TranStats,
    pub charge_initial: f64,
    pub charge_final: f64,
}

/// The charge check of a run: Σ C·y at both ends, and whether the network
/// conserves it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChargeBalance {
    /// |Σ C y(end) − Σ C y(0)| relative to Σ C·max|y(end)|
    /// ([`TranResult::charge_drift`]).
    pub drift: f64,
    /// Σ C·y is invariant: no source and no edge connects to ground, so
    /// `drift` measures the integrator (at rounding level when it is
    /// right); otherwise it is the charge exchanged with ground.
    pub conserved: bool,
}

impl TranResult {
    /// |Σ C y(end) − Σ C y(0)| relative to Σ C |y(0)|.
    pub fn charge_drift(&self, c: &Circuit) -> f64 {
        let scale: f64 = c
            .nodes
            .iter()
            .zip(&self.final_potentials)
            .map(|(n, _)| n.capacitance)
            .sum::<f64>()
            * self
                .final_potentials
                .iter()
                .fold(0.0f64, |a, b| a.max(b.abs()))
                .max(1e-300);
        (self.charge_final - self.charge_initial).abs() / scale
    }

    /// The drift of Σ C·y and whether `c` conserves it.
    pub fn charge_balance(&self, c: &Circuit) -> ChargeBalance {
        ChargeBalance {
            drift: self.charge_drift(c),
            conserved: conserves_charge(c),
        }
    }

    /// Whether the run ended at steady state: the final rate below the
    /// tolerance `steady` the run was given (`TranSpec::steady`), or, without
    /// one, at most 10⁻⁶·(1 + max|y|) V/s.
    pub fn steady_state(&self, steady: Option<f64>) -> bool {
        let scale = self
            .final_potentials
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        match steady {
            Some(t) => self.final_rate < t,
            None => self.final_rate <= 1e-6 * (1.0 + scale),
        }
    }
}

/// Σ C·y is invariant only when nothing connects to ground: no voltage or
/// current source, and no edge with an end at ground.
pub fn conserves_charge(c: &Circuit) -> bool {
    c.vsources.is_empty()
        && c.isources.is_empty()
        && c.edges
            .iter()
            .all(|e| e.a != sncircuit_model::Term::Ground && e.b != sncircuit_model::Term::Ground)
}

/// Stops the run once ‖ẏ‖∞ has stayed below the steady-state tolerance for
/// three accepted steps in a row with no waveform corner ahead.
pub(super) struct SteadyWatch {
    tol: Option<f64>,
    slow_steps: usize,
}

impl SteadyWatch {
    pub(super) fn new(tol: Option<f64>) -> SteadyWatch {
        SteadyWatch { tol, slow_steps: 0 }
    }

    /// After an accepted step at rate ‖ẏ‖∞ = `rate`: whether the run is at
    /// steady state (never while a waveform corner is still ahead).
    pub(super) fn settled(&mut self, rate: f64, corner_ahead: impl FnOnce() -> bool) -> bool {
        let Some(tl) = self.tol else { return false };
        if rate < tl && !corner_ahead() {
            self.slow_steps += 1;
            self.slow_steps >= 3
        } else {
            self.slow_steps = 0;
            false
        }
    }
}

/// The nodes beyond the divergence bound, largest first, if any.
pub(super) fn diverging(y: &[f64], bound: f64) -> Option<Vec<usize>> {
    if y.iter().all(|v| v.abs() <= bound) {
        return None;
    }
    let mut big: Vec<usize> = (0..y.len()).filter(|&k| !(y[k].abs() <= bound)).collect();
    big.sort_by(|a, b| y[*b].abs().total_cmp(&y[*a].abs()));
    Some(big)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circuit(text: &str) -> Circuit {
        let p = sncircuit_netlist::parse_str("test.cir", text, None);
        let e = sncircuit_model::elaborate(&p);
        assert!(!e.has_errors(), "{:?}", e.diagnostics);
        e.circuit.unwrap()
    }

    fn result(final_potentials: Vec<f64>, final_rate: f64, charges: (f64, f64)) -> TranResult {
        TranResult {
            times: vec![],
            rows: vec![],
            final_time: 1.0,
            final_potentials,
            final_rate,
            stop: Stop::Completed,
            stats: TranStats::new(),
            charge_initial: charges.0,
            charge_final: charges.1,
        }
    }

    /// Without a tolerance, steady means a rate of at most 1e-6·(1 + max|y|).
    #[test]
    fn steady_state_threshold() {
        // max|y| = 9: the threshold is 1e-5 V/s.
        let r = result(vec![3.0, -9.0], 0.9e-5, (0.0, 0.0));
        assert!(r.steady_state(None));
        assert!(!result(vec![3.0, -9.0], 1.1e-5, (0.0, 0.0)).steady_state(None));
        assert!(!r.steady_state(Some(0.9e-5)));
        assert!(r.steady_state(Some(2e-5)));
    }

    /// A floating network conserves Σ C·y; a resistor to ground does not.
    #[test]
    fn charge_is_conserved_only_without_ground() {
        let floating = circuit("f\nR1 a b 1\nR2 b c 2\n.end\n");
        let grounded = circuit("g\nR1 a b 1\nR2 b 0 2\n.end\n");
        let r = result(vec![1.0, 1.0, 1.0], 0.0, (3.0, 3.0 + 3e-12));
        let b = r.charge_balance(&floating);
        assert!(b.conserved && (b.drift - 1e-12).abs() < 1e-15, "{b:?}");
        assert!(!conserves_charge(&grounded));
    }

    #[test]
    fn diverging_nodes_largest_first() {
        assert_eq!(diverging(&[1.0, -2.0], 10.0), None);
        assert_eq!(
            diverging(&[20.0, 1.0, -30.0, f64::NAN], 10.0).map(|v| v.len()),
            Some(3)
        );
        assert_eq!(diverging(&[20.0, 1.0, -30.0], 10.0), Some(vec![2, 0]));
    }
}
