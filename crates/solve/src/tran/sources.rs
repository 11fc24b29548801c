//! The time-dependent sources of a transient: waveform values at a time,
//! their corners (breakpoints), and the offset charge they give each group
//! of nodes tied by voltage sources.

use super::TranSpec;
use crate::system::System;
use sncircuit_model::waveform::Resolved;
use sncircuit_model::{Circuit, SourceKind};

/// The time-dependent sources of a transient, with SPICE's defaults filled
/// in from `tstep`/`tstop`.
pub(super) struct Sources {
    waves: Vec<(SourceKind, usize, Resolved)>,
    /// Some voltage source varies: group offsets move with time.
    pub voltage: bool,
    node_cap: Vec<f64>,
}

impl Sources {
    pub(super) fn new(c: &Circuit, spec: &TranSpec) -> Sources {
        let waves: Vec<(SourceKind, usize, Resolved)> = c
            .waves
            .iter()
            .map(|w| (w.kind, w.index, w.wave.resolve(spec.tstep, spec.tstop)))
            .collect();
        Sources {
            voltage: waves.iter().any(|w| w.0 == SourceKind::Voltage),
            waves,
            node_cap: c.nodes.iter().map(|n| n.capacitance).collect(),
        }
    }

    /// Whether any source varies with time.
    pub(super) fn timed(&self) -> bool {
        !self.waves.is_empty()
    }

    /// Sets the system's source values to the waveforms at `t`.
    pub(super) fn set(&self, sys: &mut System, t: f64) {
        for (kind, i, w) in &self.waves {
            let v = w.value(t);
            match kind {
                SourceKind::Voltage => sys.vsrc[*i] = v,
                SourceKind::Current => sys.isrc[*i] = v,
            }
        }
    }

    /// The first waveform corner after `t + eps` (a breakpoint).
    pub(super) fn next_break(&self, t: f64, eps: f64) -> Option<f64> {
        self.waves
            .iter()
            .filter_map(|w| w.2.next_break(t, eps))
            .min_by(f64::total_cmp)
    }

    /// The offset charge of every group at time `t` (sources left at `t`).
    pub(super) fn offset_charge(&self, sys: &mut System, t: f64, out: &mut [f64]) {
        self.set(sys, t);
        sys.offset_charge(&self.node_cap, out);
    }
}
