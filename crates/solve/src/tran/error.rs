//! How a transient fails: the typed error, the rows computed before it, and
//! what the last rejected step was rejected for.

use super::corrector::Blame;
use crate::linsys::LinError;
use crate::system::{System, SystemError};
use sncircuit_model::Circuit;

/// A transient that could not finish.
#[derive(Debug, Clone, thiserror::Error)]
pub enum TranError {
    #[error("{0}")]
    System(#[from] SystemError),
    #[error("{0}")]
    Linear(#[from] LinError),
    /// The step fell below the minimum step (`.options delmin`).
    #[error("timestep too small at t = {time:.6e} (h = {step:.3e}): the Newton iteration does not converge there{detail}")]
    StepTooSmall {
        time: f64,
        step: f64,
        detail: String,
        /// The output rows computed before the failure.
        partial: Box<Partial>,
    },
    /// The run used, or at its recent rate would need, more than
    /// `.options maxsteps` time steps.
    #[error("{reason} at t = {time:.6e} (h = {step:.3e}; {steps} steps attempted, limit maxsteps = {limit}){detail}")]
    StepLimit {
        time: f64,
        step: f64,
        steps: u64,
        limit: u64,
        reason: String,
        detail: String,
        /// The output rows computed before the stop.
        partial: Box<Partial>,
    },
    #[error("the transient needs at least one node")]
    Empty,
}

/// Output rows computed before a transient failed (the times and recorded
/// potentials, as in [`super::TranResult`]).
#[derive(Debug, Clone, Default)]
pub struct Partial {
    pub times: Vec<f64>,
    pub rows: Vec<Vec<f64>>,
}

/// Why the last step was rejected, kept (without formatting) to explain a
/// later step limit.
#[derive(Debug, Clone, Copy)]
pub(super) enum Cause {
    /// The corrector did not converge.
    Newton(Blame),
    /// The truncation error was too large at this unknown.
    Truncation { var: usize },
}

impl Cause {
    /// The clause appended to a step-limit message.
    pub(super) fn render(&self, c: &Circuit, sys: &System) -> String {
        match self {
            Cause::Newton(b) => format!(
                "; the last rejected step failed in Newton{}",
                b.render(c, sys)
            ),
            Cause::Truncation { var } => format!(
                "; the last rejected step failed the truncation-error test at {}",
                node_of_var(c, sys, *var)
            ),
        }
    }
}

/// `node `NAME``, the first node of unknown `v` (or `unknown v`).
pub(super) fn node_of_var(c: &Circuit, sys: &System, v: usize) -> String {
    match (0..sys.nnodes).find(|&n| sys.node_var[n] == Some(v as u32)) {
        Some(n) => format!("node `{}`", c.nodes[n].name),
        None => format!("unknown {v}"),
    }
}
