//! `sncircuit op`: the DC operating point.

use crate::cli::Tolerances;
use crate::load::load;
use crate::out::{CmdResult, Failure};
use serde::Serialize;
use sncircuit_model::{family::num, Circuit};
use sncircuit_solve::op::{Dc, DcError, OpSolution};
use std::ops::ControlFlow;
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
        DcError::Stopped(p) => Failure::Interrupted(format!(
            "interrupted during {what} ({}, iteration {}, KCL residual {:.3e} A): no result was computed, nothing was written\n",
            p.strategy.name(),
            p.iterations,
            p.residual
        )),
    }
}

/// The `error` object of a failed DC solve's JSON document
/// (docs/output.md): `kind` (`no-convergence`, `no-dc-path`,
/// `over-determined`, `linear-solver`, `interrupted`), `message` and, where
/// the solver has them, the residual, the worst nodes and edges and the
/// strategies tried (or, interrupted, where it stopped).
pub fn error_json(e: &DcError) -> serde_json::Value {
    use serde_json::json;
    match e {
        DcError::NoConvergence(f) => json!({
            "kind": "no-convergence",
            "message": f.message,
            "residual_abs": f.residual_abs,
            "worst_nodes": f.worst_nodes,
            "worst_edges": f.worst_edges,
            "attempts": f.attempts,
        }),
        DcError::NetInjection { .. } => json!({"kind": "no-dc-path", "message": e.to_string()}),
        DcError::System(_) => json!({"kind": "over-determined", "message": e.to_string()}),
        DcError::Linear(_) => json!({"kind": "linear-solver", "message": e.to_string()}),
        DcError::Stopped(p) => json!({
            "kind": "interrupted",
            "message": e.to_string(),
            "progress": p,
        }),
    }
}

/// The `partial` field of a failed DC solve's JSON document: why there is
/// no (complete) result, in a few words.
pub fn partial_reason(e: &DcError, what: &str) -> String {
    match e {
        DcError::Stopped(p) => format!("interrupted during {}", p.strategy.name()),
        DcError::NoConvergence(_) => format!("{what} did not converge"),
        _ => format!("{what} has no solution"),
    }
}

/// The operating point of `c` with the progress line on a terminal
/// ([`crate::progress::OpDisplay`]); Ctrl-C stops the solve
/// ([`DcError::Stopped`]).
pub fn solve_with_progress(
    c: &Circuit,
    backend: sncircuit_solve::linsys::BackendChoice,
    quiet: bool,
) -> Result<OpSolution, DcError> {
    let mut display = crate::progress::OpDisplay::new(quiet);
    let line = display.handle();
    let r = {
        let _polling = crate::out::Polling::start();
        let mut dc = Dc::new(c, &[], backend)?;
        dc.observe(Some(Box::new(move |p| {
            display.update(p);
            if crate::out::interrupted() {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        })));
        dc.solve()
    };
    line.finish_and_clear();
    r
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
    let sol = match solve_with_progress(c, tol.solver.backend(), quiet) {
        Ok(s) => s,
        Err(e) => {
            if json {
                // The error as a document, where the result would have gone.
                let j = serde_json::json!({
                    "schema_version": crate::out::SCHEMA_VERSION,
                    "command": "op",
                    "file": path.display().to_string(),
                    "partial": partial_reason(&e, "the operating point"),
                    "error": error_json(&e),
                });
                let mut t = serde_json::to_string_pretty(&j).expect("serialisable");
                t.push('\n');
                crate::out::emit(None, t.as_bytes())?;
            }
            return Err(dc_failure(c, e, "the operating point"));
        }
    };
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
