//! Shared by tests/branch_current.rs and tests/meas_steps.rs: reading
//! `.meas` lines, and running a deck's measurements through ngspice.

use crate::common::*;
use std::path::Path;
use std::process::{Command, Stdio};

/// `name = value …` lines of a `.meas` output → (name, value).
pub fn measures(text: &str) -> Vec<(String, f64)> {
    text.lines()
        .filter_map(|l| {
            let (name, rest) = l.split_once('=')?;
            let name = name.trim();
            if name.is_empty() || name.contains(' ') {
                return None;
            }
            Some((
                name.to_string(),
                rest.split_whitespace().next()?.parse().ok()?,
            ))
        })
        .collect()
}

/// The deck exported for ngspice (`sncircuit export --ngspice`, which
/// writes every node's grounded capacitor, 1 F defaults included), with
/// its `.meas` cards put back; ngspice's `.meas` lines.
pub fn ngspice_measures(dir: &Path, deck: &Path, text: &str) -> Vec<(String, f64)> {
    let ng = dir.join("ng.cir");
    run_in(dir, &["export", "--ngspice", s(deck), "-o", s(&ng)]).ok();
    let exported = std::fs::read_to_string(&ng).unwrap();
    let mut out: String = exported
        .lines()
        .filter(|l| !l.starts_with(".print") && !l.eq_ignore_ascii_case(".end"))
        .map(|l| format!("{l}\n"))
        .collect();
    for l in text.lines().filter(|l| l.starts_with(".meas")) {
        out.push_str(l);
        out.push('\n');
    }
    out.push_str(".end\n");
    std::fs::write(&ng, out).unwrap();
    let o = Command::new("ngspice")
        .arg("-b")
        .arg(&ng)
        .current_dir(dir)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    measures(&String::from_utf8_lossy(&o.stdout))
}
