//! `sncircuit dc sweep` (Algorithm 1) and `sncircuit dc NETLIST` (`.dc` cards).

use crate::cli::{SweepArgs, Tolerances};
use crate::cmd::op::{dc_failure, pin_notes};
use crate::load::{load, load_text, Loaded};
use crate::out::{emit, write_atomic, CmdResult, Failure};
use sncircuit_model::family::num;
use sncircuit_model::{Analysis, SourceKind};
use sncircuit_solve::sweep::{grid, sweep, two_terminal, SweepResult, SweepSpec};
use sncircuit_solve::system::SweepParam;
use std::fmt::Write as _;
use std::path::Path;

fn summary(r: &SweepResult, what: &str) -> String {
    let mut s = format!(
        "{what}: {} points, {} Newton iterations ({:.2}/point), {} factorizations ({:.2}/point), first point by {}, max KCL residual {:.2e} A ({:.1e} of the tolerance at worst){}\n",
        r.points.len(),
        r.newton_iterations,
        r.iterations_per_point(),
        r.factorizations,
        r.factorizations_per_point(),
        r.first.strategy.name(),
        r.max_residual,
        r.max_normalized_residual,
        if r.arclength { ", pseudo-arclength continuation" } else { "" }
    );
    if r.refined_points > 0 {
        let _ = writeln!(s, "  {} step(s) needed refinement", r.refined_points);
    }
    for (a, b) in &r.jumps {
        let _ = writeln!(
            s,
            "  note: arclength continuation stalled at {a:e}; crossed to {b} by Newton at fixed value (a fold in between would not be traced)"
        );
    }
    s
}

pub fn run(a: SweepArgs, quiet: bool) -> CmdResult {
    let netlist = a.netlist.clone().or(a.netlist_pos.clone());
    let mut l: Loaded = match &netlist {
        Some(p) => load(p, quiet)?,
        None => {
            eprintln!("note: no netlist given; using the bundled section V network (netlists/paper/sec5.cir)");
            load_text(
                "sec5.cir (bundled)",
                &sncircuit_model::gen::paper_sec5(),
                quiet,
            )?
        }
    };
    super::apply_tolerances(&mut l.circuit.options, &a.tol)?;
    let values = grid(a.start, a.stop, a.points, a.step)
        .map_err(|e| Failure::Usage(format!("error: {e}\n")))?;
    let (c, src) = two_terminal(&l.circuit, &a.p, &a.q, &a.without).map_err(|e| {
        let help = if e.starts_with("no edge") {
            "--without takes edge names as listed by `sncircuit check --json`"
        } else {
            "name two different nodes of the netlist (see `sncircuit check`)"
        };
        Failure::Input(format!("error: {e}\n  = help: {help}\n"))
    })?;
    let to_stdout =
        |p: &Option<std::path::PathBuf>| p.as_ref().is_none_or(|p| p.as_os_str() == "-");
    if a.model_file.as_ref().is_some_and(|f| f.as_os_str() == "-") && to_stdout(&a.output) {
        return Err(Failure::Usage(
            "error: --model-file - and the CSV would both go to standard output\n  = help: give -o FILE for the CSV\n".into(),
        ));
    }
    let mut record = Vec::new();
    for n in &a.nodes {
        match c.node(n) {
            Some(i) => record.push(i),
            None => {
                return Err(Failure::Input(format!(
                    "error: --nodes: no node named `{n}`\n"
                )))
            }
        }
    }
    // --certify records every potential after the requested ones.
    let user_nodes = record.len();
    if a.certify {
        record.extend(0..c.nodes.len());
    }
    let spec = SweepSpec {
        param: SweepParam::VSource(src),
        values,
        record: record.clone(),
    };
    let r = sweep(&c, &spec, a.tol.solver.backend()).map_err(|e| dc_failure(&c, e, "the sweep"))?;
    let cert = a
        .certify
        .then(|| super::certify::sweep(&c, src, &r.points, user_nodes));
    let bounds = cert.as_ref().and_then(|b| b.as_ref().ok());
    let folded = !r.folds.is_empty();
    let mut csv = csv::Writer::from_writer(Vec::new());
    let mut head = vec!["zeta".to_string(), "mu".to_string()];
    if bounds.is_some() {
        head.extend(["mu_lo".to_string(), "mu_hi".to_string()]);
    }
    head.extend(
        a.nodes
            .iter()
            .map(|n| format!("V({})", n.to_ascii_lowercase())),
    );
    if folded {
        head.push("branch".into());
    }
    csv.write_record(&head).expect("in-memory");
    for (k, p) in r.points.iter().enumerate() {
        let mut row = vec![num(p.value), num(p.response)];
        if let Some(b) = bounds {
            row.extend([num(b[k].lo), num(b[k].hi)]);
        }
        row.extend(p.recorded[..user_nodes].iter().map(|v| num(*v)));
        if folded {
            row.push(p.branch.to_string());
        }
        csv.write_record(&row).expect("in-memory");
    }
    let bytes = csv.into_inner().expect("in-memory");
    let mut msg = summary(&r, &format!("sweep of V({},{})", a.p, a.q));
    msg.push_str(&pin_notes(&c, &r.first));
    match &cert {
        Some(Ok(b)) => {
            let (med, max) = super::certify::widths(&r.points, b);
            let _ = writeln!(
                msg,
                "certified: mu_lo ≤ μ̄ ≤ mu_hi at every point (cocontent duality); relative width median {med:.2e}, max {max:.2e}"
            );
        }
        Some(Err(e)) => {
            let _ = writeln!(
                msg,
                "warning: no certificate: {e}; columns mu_lo,mu_hi not written"
            );
        }
        None => {}
    }
    if folded {
        let _ = writeln!(
            msg,
            "warning: the terminal relation folds: {} turning point(s). The equivalent edge function does not exist there (its definition needs a unique flow for each ζ); the CSV lists every branch (column `branch`).",
            r.folds.len()
        );
        for f in &r.folds {
            let _ = writeln!(
                msg,
                "  fold at zeta = {} (mu = {})",
                num(f.value),
                num(f.response)
            );
        }
    }
    let mut model_stdout: Option<String> = None;
    if let Some(name) = &a.emit_model {
        if folded {
            eprint!("{msg}");
            return Err(Failure::NoConvergence(format!(
                "error: --emit-model {name}: the sweep folds, so ψ̄ is not a function and no pwl model was written\n"
            )));
        }
        let mut card = format!(
            "* equivalent edge function between {} and {} of {} (sncircuit dc sweep, Algorithm 1)\n.model {name} pwl",
            a.p,
            a.q,
            netlist.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "the bundled section V network".into())
        );
        let mut pts: Vec<(f64, f64)> = r.points.iter().map(|p| (p.value, p.response)).collect();
        pts.sort_by(|x, y| x.0.total_cmp(&y.0));
        pts.dedup_by(|x, y| x.0 == y.0);
        for (k, (z, m)) in pts.iter().enumerate() {
            if k % 4 == 0 {
                card.push_str("\n+");
            }
            let _ = write!(card, " ({},{})", num(*z), num(*m));
        }
        card.push('\n');
        let file = a
            .model_file
            .clone()
            .unwrap_or_else(|| format!("{name}.model").into());
        if file.as_os_str() == "-" {
            model_stdout = Some(card);
        } else {
            write_atomic(&file, card.as_bytes())?;
            let _ = writeln!(
                msg,
                "wrote .model {name} pwl ({} points) to {}",
                pts.len(),
                file.display()
            );
        }
    }
    emit(a.output.as_deref(), &bytes)?;
    if let Some(card) = model_stdout {
        emit(None, card.as_bytes())?;
    }
    if a.json {
        let j = serde_json::json!({
            "points": r.points.len(),
            "newton_iterations": r.newton_iterations,
            "factorizations": r.factorizations,
            "factorizations_per_point": r.factorizations_per_point(),
            "iterations_per_point": r.iterations_per_point(),
            "max_residual": r.max_residual,
            "max_normalized_residual": r.max_normalized_residual,
            "normalized_residuals": r.points.iter().map(|p| p.kcl).collect::<Vec<_>>(),
            "arclength": r.arclength,
            "jumps": r.jumps,
            "folds": r.folds,
            "pins": r.first.pins.iter().map(|p| serde_json::json!({
                "nodes": p.nodes.iter().map(|&i| c.nodes[i].name.clone()).collect::<Vec<_>>(),
                "reference": c.nodes[p.reference].name.clone(),
            })).collect::<Vec<_>>(),
            "first_point": r.first,
        });
        let mut j = j;
        if let Some(k) = &cert {
            j["certificate"] = match k {
                Ok(b) => {
                    let (med, max) = super::certify::widths(&r.points, b);
                    serde_json::json!({"available": true, "median_relative_width": med, "max_relative_width": max})
                }
                Err(e) => {
                    serde_json::json!({"available": false, "edge": e.edge, "reason": e.to_string()})
                }
            };
        }
        let text = format!(
            "{}\n",
            serde_json::to_string_pretty(&j).expect("serialisable")
        );
        if to_stdout(&a.output) {
            eprint!("{text}");
        } else {
            emit(None, text.as_bytes())?;
        }
    } else if !quiet {
        eprint!("{msg}");
    }
    Ok(())
}

/// Runs the `.dc` card of a netlist.
pub fn run_dot_dc(path: &Path, output: Option<&Path>, tol: &Tolerances, quiet: bool) -> CmdResult {
    let mut l = load(path, quiet)?;
    super::apply_tolerances(&mut l.circuit.options, tol)?;
    let c = &l.circuit;
    let Some((source, kind, index, start, stop, step)) = c.analyses.iter().find_map(|a| match a {
        Analysis::Dc {
            source,
            kind,
            index,
            start,
            stop,
            step,
        } => Some((source.clone(), *kind, *index, *start, *stop, *step)),
        _ => None,
    }) else {
        return Err(Failure::Input(format!(
            "error: {} has no .dc card\n  = help: add `.dc V1 0 5 0.1`, or use `sncircuit dc sweep P Q START STOP {}`\n",
            path.display(),
            path.display()
        )));
    };
    let values = grid(start, stop, None, Some(step.abs()))
        .map_err(|e| Failure::Input(format!("error: {e}\n")))?;
    let param = match kind {
        SourceKind::Voltage => SweepParam::VSource(index),
        SourceKind::Current => SweepParam::ISource(index),
    };
    let spec = SweepSpec {
        param,
        values,
        record: (0..c.nodes.len()).collect(),
    };
    let r = sweep(c, &spec, tol.solver.backend()).map_err(|e| dc_failure(c, e, "the .dc sweep"))?;
    let mut csv = csv::Writer::from_writer(Vec::new());
    let mut head = vec![source.clone()];
    head.extend(c.nodes.iter().map(|n| format!("V({})", n.name)));
    head.push(match kind {
        SourceKind::Voltage => format!("I({source})"),
        SourceKind::Current => format!("V({source})"),
    });
    let folded = !r.folds.is_empty();
    if folded {
        head.push("branch".into());
    }
    csv.write_record(&head).expect("in-memory");
    for p in &r.points {
        let mut row = vec![num(p.value)];
        row.extend(p.recorded.iter().map(|v| num(*v)));
        // SPICE reports the current through a V source from + to − inside it.
        row.push(num(match kind {
            SourceKind::Voltage => -p.response,
            SourceKind::Current => p.response,
        }));
        if folded {
            row.push(p.branch.to_string());
        }
        csv.write_record(&row).expect("in-memory");
    }
    emit(output, &csv.into_inner().expect("in-memory"))?;
    if !quiet {
        eprint!("{}", summary(&r, &format!(".dc {source}")));
        eprint!("{}", pin_notes(c, &r.first));
        for f in &r.folds {
            eprintln!(
                "warning: fold at {source} = {} (response {})",
                num(f.value),
                num(f.response)
            );
        }
    }
    Ok(())
}
