//! `sncircuit`: solve signed nonlinear resistive/RC networks the way SPICE
//! does. The commands are thin glue over the library crates:
//! `sncircuit-netlist` (text → deck), `sncircuit-model` (deck → circuit),
//! `sncircuit-solve` (operating points, sweeps, transients) and
//! `sncircuit-analysis` (the theory).

mod cli;
mod cmd;
mod load;
mod out;

use std::process::ExitCode;

fn main() -> ExitCode {
    match cli::run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let msg = e.message();
            if !msg.is_empty() {
                eprint!("{msg}");
                if !msg.ends_with('\n') {
                    eprintln!();
                }
            }
            ExitCode::from(e.code())
        }
    }
}
