//! Loading a netlist: parse, elaborate, print diagnostics.

use crate::out::Failure;
use sncircuit_model::{elaborate, Circuit};
use sncircuit_netlist::{Diagnostic, Parsed};
use std::io::IsTerminal;
use std::path::Path;

/// A loaded circuit with its sources (for messages) and warnings.
pub struct Loaded {
    pub parsed: Parsed,
    pub circuit: Circuit,
    pub warnings: Vec<Diagnostic>,
}

fn color() -> bool {
    std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none()
}

/// Renders diagnostics against the parsed sources.
pub fn render(parsed: &Parsed, diags: &[Diagnostic]) -> String {
    let c = color();
    diags.iter().map(|d| d.render(&parsed.sources, c)).collect()
}

fn finish(parsed: Parsed, quiet_warnings: bool) -> Result<Loaded, Failure> {
    let e = elaborate(&parsed);
    let warnings: Vec<Diagnostic> = e
        .diagnostics
        .iter()
        .filter(|d| !d.is_error())
        .cloned()
        .collect();
    match e.circuit {
        Some(circuit) if !e.has_errors() => {
            if !quiet_warnings && !warnings.is_empty() {
                eprint!("{}", render(&parsed, &warnings));
            }
            Ok(Loaded {
                parsed,
                circuit,
                warnings,
            })
        }
        _ => {
            let errors = e.diagnostics.iter().filter(|d| d.is_error()).count();
            let mut msg = render(&parsed, &e.diagnostics);
            msg.push_str(&format!(
                "error: {} error{} in the netlist; nothing was run\n",
                errors,
                if errors == 1 { "" } else { "s" }
            ));
            Err(Failure::Input(msg))
        }
    }
}

/// Loads a netlist file.
pub fn load(path: &Path, quiet_warnings: bool) -> Result<Loaded, Failure> {
    finish(sncircuit_netlist::parse_file(path), quiet_warnings)
}

/// Loads a netlist held in memory (bundled netlists).
pub fn load_text(name: &str, text: &str, quiet_warnings: bool) -> Result<Loaded, Failure> {
    finish(
        sncircuit_netlist::parse_str(name, text, None),
        quiet_warnings,
    )
}
