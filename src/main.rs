//! `sncircuit`: solve signed nonlinear resistive/RC networks the way SPICE
//! does. The commands are thin glue over the library crates:
//! `sncircuit-netlist` (text → deck), `sncircuit-model` (deck → circuit),
//! `sncircuit-solve` (operating points, sweeps, transients) and
//! `sncircuit-analysis` (the theory).

// `!(x > 0.0)` rejects NaN on purpose; clap's derive enums are built once.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::large_enum_variant)]

mod cli;
mod cmd;
mod load;
mod out;
mod plot;
mod progress;
mod raw;

use std::process::ExitCode;

fn main() -> ExitCode {
    out::install_signal_handler();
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
