//! `sncircuit export --ngspice`.

use crate::load::load;
use crate::out::{CmdResult, Failure};
use sncircuit_model::export::{to_ngspice, ExportOptions};
use std::path::Path;

pub fn run(path: &Path, output: Option<&Path>, linearize: Option<f64>, quiet: bool) -> CmdResult {
    if let Some(e) = linearize {
        if !(e > 0.0 && e.is_finite()) {
            return Err(Failure::Usage(format!(
                "error: --linearize {e} must be a positive number"
            )));
        }
    }
    let l = load(path, quiet)?;
    let inputs = crate::out::inputs(&l.parsed);
    let inputs: Vec<&Path> = inputs.iter().map(|p| p.as_path()).collect();
    let mut out = crate::out::Output::open(output, &inputs)?;
    let text = to_ngspice(
        &l.circuit,
        &ExportOptions {
            linearize,
            note: Some(format!("source: {}", path.display())),
        },
    );
    out.w().write_all(text.as_bytes()).map_err(|e| out.err(e))?;
    out.finish()
}
