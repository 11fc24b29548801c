//! One module per command.

pub mod analyze;
pub mod certify;
pub mod check;
pub mod export;
pub mod gen;
pub mod op;
pub mod plot;
pub mod sweep;
pub mod tran;

use crate::cli::Tolerances;
use sncircuit_model::Options;

/// Applies command-line tolerance overrides to the circuit's options.
pub fn apply_tolerances(o: &mut Options, t: &Tolerances) -> Result<(), crate::out::Failure> {
    let bad = |n: &str, v: f64| {
        crate::out::Failure::Usage(format!("error: --{n} {} is out of range\n  = help: tolerances are positive numbers, e.g. --reltol 1e-6", sncircuit_model::family::num(v)))
    };
    if let Some(v) = t.reltol {
        if !(v > 0.0 && v < 1.0) {
            return Err(bad("reltol", v));
        }
        o.reltol = v;
    }
    if let Some(v) = t.abstol {
        if !(v > 0.0) {
            return Err(bad("abstol", v));
        }
        o.abstol = v;
    }
    if let Some(v) = t.vntol {
        if !(v > 0.0) {
            return Err(bad("vntol", v));
        }
        o.vntol = v;
    }
    if let Some(v) = t.gmin {
        if !(v >= 0.0) {
            return Err(bad("gmin", v));
        }
        o.gmin = v;
    }
    Ok(())
}
