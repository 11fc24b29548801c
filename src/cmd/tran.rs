//! `sncircuit tran` (see the transient engine).
use crate::cli::TranArgs;
use crate::out::{CmdResult, Failure};
pub fn run(_a: TranArgs, _quiet: bool) -> CmdResult {
    Err(Failure::Usage("tran: work in progress".into()))
}
