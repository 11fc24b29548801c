//! The per-accepted-step hook of a transient: each accepted point with the
//! node potentials and the integrator's own node rates ẏ, for outputs that
//! must be consistent with the step taken (branch currents, `.meas` on the
//! accepted points as ngspice evaluates them).
//!
//! The rates are the discretised ones of the formula of the step's last
//! stage (the BDF2 stage of TR-BDF2, or the step's BDF2/backward-Euler
//! formula), ẏ = (y − a1·y₁ − a2·y₂)/(h·β), applied to every node potential
//! (source-driven nodes too): `rates::LastStage`.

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

/// Scratch for the rates (allocated once per run): filled by
/// `rates::LastStage::node_rates` at every accepted step.
pub(super) struct Rates {
    pub scratch: Vec<f64>,
    pub rates: Vec<f64>,
}

impl Rates {
    pub(super) fn new(nnodes: usize) -> Rates {
        Rates {
            scratch: vec![0.0; nnodes],
            rates: vec![0.0; nnodes],
        }
    }
}
