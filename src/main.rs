//! `sncircuit`: solve signed nonlinear resistive/RC networks the way SPICE
//! does. The commands are thin glue over the library crates:
//! `sncircuit-netlist` (text → deck), `sncircuit-model` (deck → circuit),
//! `sncircuit-solve` (operating points, sweeps, transients) and
//! `sncircuit-analysis` (the theory).

mod cli;
mod cmd;
mod load;
mod out;
mod plot;
mod progress;
mod raw;

use std::process::ExitCode;

/// Debug output of the solver goes through the `log` crate. `RUST_LOG`
/// selects it (`RUST_LOG=sncircuit_solve=debug`); `SNCIRCUIT_DEBUG=1`, the
/// older switch, turns on every debug message of the solver. Messages are
/// printed to standard error as they are, without a prefix.
fn init_logging() {
    use std::io::Write;
    let mut b = env_logger::Builder::new();
    b.filter_level(log::LevelFilter::Warn);
    if std::env::var_os("SNCIRCUIT_DEBUG").is_some() {
        b.filter_module("sncircuit_solve", log::LevelFilter::Debug);
    }
    if let Ok(spec) = std::env::var("RUST_LOG") {
        b.parse_filters(&spec);
    }
    b.format(|buf, rec| writeln!(buf, "{}", rec.args()));
    b.init();
}

fn main() -> ExitCode {
    init_logging();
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
