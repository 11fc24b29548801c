//! `sncircuit op`: the DC operating point.

use crate::cli::Tolerances;
use crate::load::load;
use crate::out::{CmdResult, Failure};
use serde::Serialize;
use sncircuit_model::{family::num, Circuit};
use sncircuit_solve::op::{DcError, OpSolution};
use std::path::Path;

/// Maps a solver error to a failure with exit code and message.
pub fn dc_failure(c: &Circuit, e: DcError, what: &str) -> Failure {
    let _ = c;
    match e {
        DcError::NoConvergence(f) => Failure::NoConvergence(format!(
            "error: {what} did not converge\n  {}\n  = help: check that a DC solution exists (active edges can rule one out); raising .options itl1 or loosening reltol may help\n",
            f.to_string().replace('\n', "\n  ")
        )),
        DcError::NetInjection { .. } => Failure::NoConvergence(format!(
            "error: {e}\n  = help: give the component a DC path to ground or balance its current sources\n"
        )),
        DcError::System(s) => Failure::Input(format!(
            "error: {s}\n  = help: a loop of ideal voltage sources over-determines the potentials; remove one source of the loop\n"
        )),
        DcError::Linear(l) => Failure::NoConvergence(format!("error: {what}: {l}\n")),
    }
}

#[derive(Serialize)]
struct Named<'a> {
    /// docs/output.md
    schema_version: u32,
    command: &'static str,
    nodes: Vec<(&'a str, f64)>,
    edges: Vec<EdgeOut<'a>>,
    voltage_sources: Vec<(&'a str, f64)>,
    solution: &'a OpSolution,
    #[serde(skip_serializing_if = "Option::is_none")]
    certificate: Option<serde_json::Value>,
}

#[derive(Serialize)]
struct EdgeOut<'a> {
    name: &'a str,
    tension: f64,
    flow: f64,
    cocontent: f64,
}

/// Text for the pinned (floating) components.
pub fn pin_notes(c: &Circuit, sol: &OpSolution) -> String {
    let mut s = String::new();
    for p in &sol.pins {
        let names: Vec<&str> = p
            .nodes
            .iter()
            .take(6)
            .map(|&i| c.nodes[i].name.as_str())
            .collect();
        s.push_str(&format!(
            "note: component {{{}{}}} has no DC path to ground; its potentials are relative to {} = 0 V\n",
            names.join(", "),
            if p.nodes.len() > 6 { ", …" } else { "" },
            c.nodes[p.reference].name
        ));
    }
    s
}

pub fn run(path: &Path, json: bool, tol: &Tolerances, quiet: bool, certify: bool) -> CmdResult {
    let mut l = load(path, quiet || json)?;
    super::apply_tolerances(&mut l.circuit.options, tol)?;
    let c = &l.circuit;
    let sol = sncircuit_solve::op::operating_point(c, tol.solver.backend())
        .map_err(|e| dc_failure(c, e, "the operating point"))?;
    let cert = certify.then(|| super::certify::op(c, &sol.potentials));
    if json {
        let n = Named {
            schema_version: crate::out::SCHEMA_VERSION,
            command: "op",
            nodes: c
                .nodes
                .iter()
                .zip(&sol.potentials)
                .map(|(n, v)| (n.name.as_str(), *v))
                .collect(),
            edges: c
                .edges
                .iter()
                .enumerate()
                .map(|(k, e)| EdgeOut {
                    name: &e.name,
                    tension: sol.tensions[k],
                    flow: sol.flows[k],
                    cocontent: e.func.cocontent(sol.tensions[k]),
                })
                .collect(),
            voltage_sources: c
                .vsources
                .iter()
                .zip(&sol.source_currents)
                .map(|(s, i)| (s.name.as_str(), *i))
                .collect(),
            solution: &sol,
            certificate: cert.as_ref().map(|k| super::certify::op_json(c, k)),
        };
        let mut t = serde_json::to_string_pretty(&n).expect("serialisable");
        t.push('\n');
        return crate::out::emit(None, t.as_bytes());
    }
    let mut o = String::new();
    o.push_str(&format!(
        "operating point of {} ({}, {} iterations, {} factorizations)\n",
        path.display(),
        sol.strategy.name(),
        sol.iterations,
        sol.factorizations
    ));
    o.push_str(&format!(
        "KCL residual {:.2e} A (relative {:.2e}); branch mismatch {:.2e} V; reltol={} abstol={} vntol={} gmin={}\n",
        sol.residual_abs,
        sol.residual_rel,
        sol.branch_mismatch,
        num(sol.tolerances.reltol),
        num(sol.tolerances.abstol),
        num(sol.tolerances.vntol),
        num(sol.tolerances.gmin)
    ));
    o.push_str(&pin_notes(c, &sol));
    let w = c
        .nodes
        .iter()
        .map(|n| n.name.len())
        .chain(c.edges.iter().map(|e| e.name.len()))
        .max()
        .unwrap_or(4)
        .max(6);
    o.push_str("\nnode potentials (V)\n");
    for (n, v) in c.nodes.iter().zip(&sol.potentials) {
        o.push_str(&format!("  {:w$}  {:>14.8e}\n", n.name, v + 0.0));
    }
    if !c.edges.is_empty() {
        o.push_str(&format!(
            "\n  {:w$}  {:>14}  {:>14}  {:>14}\n",
            "edge", "tension (V)", "flow (A)", "cocontent"
        ));
        for (k, e) in c.edges.iter().enumerate() {
            o.push_str(&format!(
                "  {:w$}  {:>14.6e}  {:>14.6e}  {:>14.6e}\n",
                e.name,
                sol.tensions[k],
                sol.flows[k],
                e.func.cocontent(sol.tensions[k])
            ));
        }
    }
    if !c.vsources.is_empty() {
        o.push_str("\nvoltage sources: current delivered out of the + terminal (A)\n");
        for (s, i) in c.vsources.iter().zip(&sol.source_currents) {
            o.push_str(&format!("  {:w$}  {:>14.8e}\n", s.name, i));
        }
    }
    o.push_str(&format!("\ntotal cocontent {:.10e}\n", sol.cocontent));
    if let Some(k) = &cert {
        o.push_str(&super::certify::op_text(c, k));
    }
    crate::out::emit(None, o.as_bytes())
}
