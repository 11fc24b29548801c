//! The energy rejection: L = Σ_k G_k(v_k) − (power of current sources) is a
//! Lyapunov function of every single-integrator network (C·ẏ = −∇L), and a
//! backward-Euler step never increases it. BDF2 can (spurious oscillation
//! around finite-time consensus, where ψ is not Lipschitz); such a step is
//! redone with backward Euler.

use crate::newton::Edges;
use crate::system::System;

/// The network's Lyapunov function at potentials y (`v`: scratch for the
/// tensions).
pub(super) fn energy(sys: &System, edges: &Edges, y: &[f64], v: &mut [f64]) -> f64 {
    sys.tensions(y, v);
    let g: f64 = v
        .iter()
        .enumerate()
        .map(|(k, vk)| edges.cocontent(k, *vk))
        .sum();
    g + sys.source_power(y)
}

/// The energy of the last accepted step and the largest seen, against which
/// a step's increase is judged.
pub(super) struct EnergyGuard {
    last: f64,
    reference: f64,
}

impl EnergyGuard {
    /// A guard starting from the initial energy `l0`.
    pub(super) fn new(l0: f64) -> EnergyGuard {
        EnergyGuard {
            last: l0,
            reference: l0.abs(),
        }
    }

    /// Whether a step ending at energy `l_new` raised the energy beyond
    /// rounding. (Time-dependent sources and floating capacitors put energy
    /// in: the caller applies the test only without them, to BDF2 steps.)
    pub(super) fn rises(&self, l_new: f64) -> bool {
        let allow = 1e-9 * (self.last.abs() + l_new.abs()) + 1e-13 * self.reference;
        l_new > self.last + allow
    }

    /// Records the energy of an accepted step.
    pub(super) fn accept(&mut self, l_new: f64) {
        self.last = l_new;
        self.reference = self.reference.max(l_new.abs());
    }
}
