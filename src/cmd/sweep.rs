//! `sncircuit dc sweep` (Algorithm 1) and `sncircuit dc NETLIST` (`.dc` cards).

use crate::cli::{SweepArgs, Tolerances, ViewArgs};
use crate::cmd::op::{dc_failure, pin_notes};
use crate::load::{load, load_text, Loaded};
use crate::out::{check_distinct, emit, CmdResult, Failure, Output, Polling};
use crate::plot::{DcFig, Figure, SweepFig};
use crate::raw::{Column, Format, Table, VarType};
use sncircuit_model::family::num;
use sncircuit_model::{Analysis, SourceKind};
use sncircuit_solve::sweep::{
    grid, point_count, sweep_observed, two_terminal, GridError, PwlError, SweepPoint, SweepResult,
    SweepSpec, TerminalError,
};
use sncircuit_solve::system::SweepParam;
use std::fmt::Write as _;
use std::ops::ControlFlow;
use std::path::Path;

/// A grid error as the CLI says it: the step and the point count are the
/// `--step` and `--points` options (a `.dc` card's step is reported as
/// `--step` too).
fn grid_message(e: &GridError) -> String {
    match e {
        GridError::NonFiniteBounds => e.to_string(),
        GridError::BadStep { step } => format!("--step {} must be a positive number", num(*step)),
        GridError::TooManySteps {
            start,
            stop,
            step,
            count,
        } => format!(
            "the sweep from {} to {} with --step {} would have {} points (limit 10^7); use a larger step",
            num(*start),
            num(*stop),
            num(*step),
            point_count(*count)
        ),
        GridError::StepBelowResolution { step, at } => format!(
            "--step {} is below the resolution of a double at {}; use a larger step",
            num(*step),
            num(*at)
        ),
        GridError::NoPoints => "--points must be at least 1".into(),
        GridError::TooManyPoints => "--points is limited to 10^7".into(),
    }
}

/// A two-terminal error as the CLI says it, with a suggestion for a
/// misspelt node and help on which option to fix.
fn terminal_failure(c: &sncircuit_model::Circuit, e: &TerminalError) -> Failure {
    let (msg, help) = match e {
        TerminalError::NoEdge(_) => (
            e.to_string(),
            "--without takes edge names as listed by `sncircuit check --json`",
        ),
        TerminalError::NoNode(n) => {
            let names: Vec<&str> = c.nodes.iter().map(|x| x.name.as_str()).collect();
            let msg = match sncircuit_netlist::suggest(&n.to_ascii_lowercase(), &names) {
                Some(s) => format!("{e} (did you mean `{s}`?)"),
                None => e.to_string(),
            };
            (
                msg,
                "name two different nodes of the netlist (see `sncircuit check`)",
            )
        }
        TerminalError::SameNode(..) => (
            e.to_string(),
            "name two different nodes of the netlist (see `sncircuit check`)",
        ),
    };
    Failure::Input(format!("error: {msg}\n  = help: {help}\n"))
}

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

/// Runs a sweep with the progress bar, Ctrl-C and partial results: the
/// points computed before a failure or an interrupt are returned with it.
fn run_sweep(
    c: &sncircuit_model::Circuit,
    spec: &SweepSpec,
    backend: sncircuit_solve::linsys::BackendChoice,
    quiet: bool,
) -> (
    Result<SweepResult, sncircuit_solve::op::DcError>,
    Vec<SweepPoint>,
    bool,
) {
    run_sweep_keeping(c, spec, backend, quiet, usize::MAX)
}

/// [`run_sweep`] whose partial results keep only the first `keep` recorded
/// values of each point (`dc sweep --certify` records every potential for
/// the certificate, but a partial table shows only the requested ones).
fn run_sweep_keeping(
    c: &sncircuit_model::Circuit,
    spec: &SweepSpec,
    backend: sncircuit_solve::linsys::BackendChoice,
    quiet: bool,
    keep: usize,
) -> (
    Result<SweepResult, sncircuit_solve::op::DcError>,
    Vec<SweepPoint>,
    bool,
) {
    let pb = crate::progress::bar(spec.values.len() as u64, "sweep", quiet);
    let mut seen: Vec<SweepPoint> = Vec::new();
    let mut broke = false;
    let r = {
        let _polling = Polling::start();
        let mut observe = |p: &SweepPoint| -> ControlFlow<()> {
            let mut q = p.clone();
            if q.recorded.len() > keep {
                q.recorded.truncate(keep);
                q.recorded.shrink_to_fit();
            }
            seen.push(q);
            pb.set_position((seen.len() as u64).min(spec.values.len() as u64));
            if crate::out::interrupted() {
                broke = true;
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        };
        sweep_observed(c, spec, backend, Some(&mut observe))
    };
    pb.finish_and_clear();
    (r, seen, broke)
}

/// The outputs of a sweep, opened before it runs: the table (CSV or
/// rawfile) and, with `--plot`, the picture.
struct Outputs {
    table: Output,
    format: Format,
    plot: Option<Output>,
    title: String,
}

/// The columns of a sweep's table: the leading ones, a `V(node)` per name,
/// an optional last one, then `branch` when the sweep folds.
struct Cols<'a> {
    first: Vec<Column>,
    nodes: &'a [String],
    last: Option<Column>,
}

impl Outputs {
    /// Writes the points as a table (`partial`: the reason they stop early)
    /// and, with `--plot`, the picture `fig` draws with the given title
    /// (the table's, with `— partial: REASON` when partial).
    fn write(
        self,
        cols: Cols<'_>,
        points: &[SweepPoint],
        row: &dyn Fn(usize, &SweepPoint) -> Vec<f64>,
        partial: Option<&str>,
        fig: &dyn Fn(String) -> Figure,
    ) -> CmdResult {
        let folded = points.iter().any(|p| p.branch > 0);
        let mut c = cols.first;
        c.extend(cols.nodes.iter().map(|n| Column::node(n)));
        c.extend(cols.last);
        if folded {
            c.push(Column::new("branch", "branch", VarType::NoType));
        }
        let mut t = Table::start(
            self.table,
            self.format,
            &self.title,
            "DC transfer characteristic",
            &c,
        )?;
        for (k, p) in points.iter().enumerate() {
            let mut v = row(k, p);
            if folded {
                v.push(p.branch as f64);
            }
            t.row(&v)?;
        }
        t.finish(partial)?;
        if let Some(o) = self.plot {
            let title = match partial {
                Some(p) => format!("{} — partial: {p}", self.title),
                None => self.title,
            };
            crate::plot::write(o, &fig(title))?;
        }
        Ok(())
    }
}

fn sweep_fig(
    title: String,
    points: &[SweepPoint],
    folds: &[(f64, f64)],
    x: &str,
    y: &str,
) -> Figure {
    Figure::Sweep(SweepFig {
        title,
        zeta: points.iter().map(|p| p.value).collect(),
        mu: points.iter().map(|p| p.response).collect(),
        branch: points.iter().map(|p| p.branch).collect(),
        folds: folds.to_vec(),
        x_label: x.into(),
        y_label: y.into(),
    })
}

/// The netlist's name in JSON documents.
fn file_name(p: Option<&Path>) -> String {
    p.map(|p| p.display().to_string())
        .unwrap_or_else(|| "sec5.cir (bundled)".into())
}

/// The table's path in JSON documents (`-` for standard output).
fn output_name(p: Option<&Path>) -> String {
    p.map(|p| p.display().to_string())
        .unwrap_or_else(|| "-".into())
}

/// The summary document of a sweep (docs/output.md), for `dc sweep` and
/// `dc NETLIST` alike.
fn summary_json(
    command: &str,
    file: &str,
    output: &str,
    partial: Option<String>,
    c: &sncircuit_model::Circuit,
    r: &SweepResult,
) -> serde_json::Value {
    // The only partial result a sweep returns is an interrupted one.
    let error = partial.as_ref().map(|p| {
        serde_json::json!({
            "kind": "interrupted",
            "message": p,
            "value": r.points.last().map(|p| p.value),
        })
    });
    let mut j = serde_json::json!({
        "schema_version": crate::out::SCHEMA_VERSION,
        "command": command,
        "file": file,
        "output": output,
        "partial": partial,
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
    if let Some(e) = error {
        j["error"] = e;
    }
    j
}

/// The document of a sweep that failed (exit 3, or 130 when Ctrl-C
/// stopped its first point): `partial` (why), `error` (as for `op`, with
/// `value`, the last point computed, or null), and the counters of the
/// points computed before it.
fn failure_json(
    command: &str,
    file: &str,
    output: &str,
    why: &str,
    e: &sncircuit_solve::op::DcError,
    seen: &[SweepPoint],
) -> serde_json::Value {
    let mut err = super::op::error_json(e);
    err["value"] = serde_json::json!(seen.last().map(|p| p.value));
    serde_json::json!({
        "schema_version": crate::out::SCHEMA_VERSION,
        "command": command,
        "file": file,
        "output": output,
        "partial": why,
        "error": err,
        "points": seen.len(),
        "newton_iterations": seen.iter().map(|p| p.iterations).sum::<usize>(),
        "factorizations": seen.iter().map(|p| p.factorizations).sum::<usize>(),
        "max_residual": seen.iter().map(|p| p.residual_abs).fold(0.0, f64::max),
        "max_normalized_residual": seen.iter().map(|p| p.kcl).fold(0.0, f64::max),
        "normalized_residuals": seen.iter().map(|p| p.kcl).collect::<Vec<_>>(),
    })
}

/// Writes a sweep's JSON document: on standard error when the table goes
/// to standard output, else on standard output.
fn emit_doc(doc: &serde_json::Value, table_to_stdout: bool) -> CmdResult {
    let text = format!(
        "{}\n",
        serde_json::to_string_pretty(doc).expect("serialisable")
    );
    if table_to_stdout {
        eprint!("{text}");
        Ok(())
    } else {
        emit(None, text.as_bytes())
    }
}

pub fn run(a: SweepArgs, quiet: bool) -> CmdResult {
    let netlist = a.netlist.clone().or(a.netlist_pos.clone());
    let model_path = a.emit_model.as_ref().map(|name| {
        a.model_file
            .clone()
            .unwrap_or_else(|| format!("{name}.model").into())
    });
    let model_to_file = model_path.as_ref().filter(|p| p.as_os_str() != "-");
    check_distinct(&[
        ("-o", a.output.as_deref()),
        ("--model-file", model_to_file.map(|p| p.as_path())),
        ("--plot", a.view.plot.as_deref()),
    ])?;
    if let Some(p) = &a.view.plot {
        crate::plot::check_extension(p)?;
    }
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
        .map_err(|e| Failure::Usage(format!("error: {}\n", grid_message(&e))))?;
    let (c, src) = two_terminal(&l.circuit, &a.p, &a.q, &a.without)
        .map_err(|e| terminal_failure(&l.circuit, &e))?;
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
    // Every output is opened (checked) before the sweep runs.
    let inputs = crate::out::inputs(&l.parsed);
    let inputs: Vec<&Path> = inputs.iter().map(|p| p.as_path()).collect();
    let out = Output::open(a.output.as_deref(), &inputs)?;
    let model_out = match model_to_file {
        Some(p) => Some(Output::open(Some(p), &inputs)?),
        None => None,
    };
    let plot_out = match &a.view.plot {
        Some(p) => Some(Output::open(Some(p), &inputs)?),
        None => None,
    };
    let outs = Outputs {
        table: out,
        format: Format::of(a.output.as_deref(), a.view.raw_format),
        plot: plot_out,
        title: format!("sncircuit dc sweep {} {}", a.p, a.q),
    };
    let node_names: Vec<String> = a.nodes.iter().map(|n| n.to_ascii_lowercase()).collect();
    let first_cols = vec![
        Column::new("zeta", "zeta", VarType::Voltage),
        Column::new("mu", "mu", VarType::Current),
    ];
    // The requested potentials (--certify records every node after them).
    let row = |_: usize, p: &SweepPoint| {
        let mut v = vec![p.value, p.response];
        v.extend(p.recorded[..user_nodes].iter().copied());
        v
    };
    let x_label = format!("ζ = V({}) − V({}) (V)", a.p, a.q);
    let y_label = "flow μ into the network at the + terminal (A)";
    let (res, seen, broke) =
        run_sweep_keeping(&c, &spec, a.tol.solver.backend(), quiet, user_nodes);
    let r = match res {
        Ok(r) => r,
        Err(e) => {
            let why = format!("the sweep failed after {} points", seen.len());
            let n = seen.len();
            // Nothing computed: nothing written (an existing file is kept).
            if n > 0 {
                outs.write(
                    Cols {
                        first: first_cols,
                        nodes: &node_names,
                        last: None,
                    },
                    &seen,
                    &row,
                    Some(&why),
                    &|t| sweep_fig(t, &seen, &[], &x_label, y_label),
                )?;
            }
            if a.json {
                let doc = failure_json(
                    "dc sweep",
                    &file_name(netlist.as_deref()),
                    &output_name(a.output.as_deref()),
                    &why,
                    &e,
                    &seen,
                );
                emit_doc(&doc, to_stdout(&a.output))?;
            }
            let mut f = dc_failure(&c, e, "the sweep");
            if n > 0 {
                if let Failure::NoConvergence(m) | Failure::Diverged(m) | Failure::Input(m) = &mut f
                {
                    m.push_str(&format!("  = note: the {n} points computed before it were written, marked partial\n"));
                }
            }
            return Err(f);
        }
    };
    let partial = broke.then(|| format!("interrupted after {} points", r.points.len()));
    let cert = a
        .certify
        .then(|| super::certify::sweep(&c, src, &r.points, user_nodes));
    let bounds = cert.as_ref().and_then(|b| b.as_ref().ok());
    let mut first_cols = first_cols;
    if bounds.is_some() {
        first_cols.extend([
            Column::new("mu_lo", "mu_lo", VarType::Current),
            Column::new("mu_hi", "mu_hi", VarType::Current),
        ]);
    }
    let row_certified = |k: usize, p: &SweepPoint| {
        let mut v = vec![p.value, p.response];
        if let Some(b) = bounds {
            v.extend([b[k].lo, b[k].hi]);
        }
        v.extend(p.recorded[..user_nodes].iter().copied());
        v
    };
    let folded = !r.folds.is_empty();
    let folds: Vec<(f64, f64)> = r.folds.iter().map(|f| (f.value, f.response)).collect();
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
        let comment = format!(
            "equivalent edge function between {} and {} of {} (sncircuit dc sweep, Algorithm 1)",
            a.p,
            a.q,
            netlist
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_else(|| "the bundled section V network".into())
        );
        let model = match r.pwl_model(name, &comment) {
            Ok(m) => m,
            Err(PwlError::Folds { .. }) => {
                eprint!("{msg}");
                // Nothing is written: the run asked for a model it cannot have.
                return Err(Failure::NoConvergence(format!(
                    "error: --emit-model {name}: the sweep folds, so ψ̄ is not a function and no pwl model was written\n"
                )));
            }
        };
        let file = model_path.clone().unwrap_or_default();
        if let Some(mut o) = model_out {
            o.w()
                .write_all(model.card.as_bytes())
                .map_err(|e| o.err(e))?;
            o.finish()?;
            let _ = writeln!(
                msg,
                "wrote .model {name} pwl ({} points) to {}",
                model.points,
                file.display()
            );
        } else {
            model_stdout = Some(model.card);
        }
    }
    outs.write(
        Cols {
            first: first_cols,
            nodes: &node_names,
            last: None,
        },
        &r.points,
        &row_certified,
        partial.as_deref(),
        &|t| sweep_fig(t, &r.points, &folds, &x_label, y_label),
    )?;
    if let Some(card) = model_stdout {
        emit(None, card.as_bytes())?;
    }
    if a.json {
        let j = summary_json(
            "dc sweep",
            &file_name(netlist.as_deref()),
            &output_name(a.output.as_deref()),
            partial.clone(),
            &c,
            &r,
        );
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
        emit_doc(&j, to_stdout(&a.output))?;
    } else if !quiet {
        eprint!("{msg}");
    }
    if let Some(p) = partial {
        return Err(Failure::Interrupted(format!(
            "{p}; the points computed so far were written, marked partial\n"
        )));
    }
    Ok(())
}

/// Where `dc NETLIST` writes: the table (`-o`), the picture (`--plot`,
/// with `--raw-format`) and whether the summary is JSON.
pub struct DotDcOut<'a> {
    pub output: Option<&'a Path>,
    pub view: &'a ViewArgs,
    pub json: bool,
}

/// The picture of a `.dc` sweep: the node potentials and the source's
/// response against the swept value.
fn dot_dc_fig(
    title: String,
    c: &sncircuit_model::Circuit,
    source: &str,
    kind: SourceKind,
    points: &[SweepPoint],
    row: &dyn Fn(usize, &SweepPoint) -> Vec<f64>,
) -> Figure {
    let n = c.nodes.len();
    let rows: Vec<Vec<f64>> = points.iter().enumerate().map(|(k, p)| row(k, p)).collect();
    let (x_unit, response_label, response_desc) = match kind {
        SourceKind::Voltage => (
            "V",
            format!("I({source}) (A)"),
            format!("I({source}): current through {source} from + to −"),
        ),
        SourceKind::Current => (
            "A",
            format!("V({source}) (V)"),
            format!("V({source}): voltage across {source}, + minus −"),
        ),
    };
    Figure::Dc(DcFig {
        title,
        x_label: format!("{source}, the swept source ({x_unit})"),
        values: rows.iter().map(|r| r[0]).collect(),
        names: c.nodes.iter().map(|n| n.name.clone()).collect(),
        traces: (0..n)
            .map(|k| rows.iter().map(|r| r[1 + k]).collect())
            .collect(),
        cluster_tol: c.options.cluster_tol,
        response_label,
        response_desc,
        response: rows.iter().map(|r| r[1 + n]).collect(),
    })
}

/// Runs the `.dc` card of a netlist.
pub fn run_dot_dc(path: &Path, to: DotDcOut<'_>, tol: &Tolerances, quiet: bool) -> CmdResult {
    let output = to.output;
    check_distinct(&[("-o", output), ("--plot", to.view.plot.as_deref())])?;
    if let Some(p) = &to.view.plot {
        crate::plot::check_extension(p)?;
    }
    let mut l = load(path, quiet)?;
    super::apply_tolerances(&mut l.circuit.options, tol)?;
    let c = &l.circuit;
    let inputs = crate::out::inputs(&l.parsed);
    let inputs: Vec<&Path> = inputs.iter().map(|p| p.as_path()).collect();
    let out = Output::open(output, &inputs)?;
    let plot_out = match &to.view.plot {
        Some(p) => Some(Output::open(Some(p), &inputs)?),
        None => None,
    };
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
        .map_err(|e| Failure::Input(format!("error: {}\n", grid_message(&e))))?;
    let param = match kind {
        SourceKind::Voltage => SweepParam::VSource(index),
        SourceKind::Current => SweepParam::ISource(index),
    };
    let spec = SweepSpec {
        param,
        values,
        record: (0..c.nodes.len()).collect(),
    };
    let outs = Outputs {
        table: out,
        format: Format::of(output, to.view.raw_format),
        plot: plot_out,
        title: format!("sncircuit dc {}", path.display()),
    };
    let first = vec![Column::new(
        source.clone(),
        format!("{}-sweep", source.to_ascii_lowercase()),
        match kind {
            SourceKind::Voltage => VarType::Voltage,
            SourceKind::Current => VarType::Current,
        },
    )];
    let last = match kind {
        SourceKind::Voltage => Column::new(
            format!("I({source})"),
            format!("i({})", source.to_ascii_lowercase()),
            VarType::Current,
        ),
        SourceKind::Current => Column::new(
            format!("V({source})"),
            format!("v({})", source.to_ascii_lowercase()),
            VarType::Voltage,
        ),
    };
    let names: Vec<String> = c.nodes.iter().map(|n| n.name.clone()).collect();
    let row = |_: usize, p: &SweepPoint| {
        let mut v = vec![p.value];
        v.extend(p.recorded.iter().copied());
        // SPICE reports the current through a V source from + to − inside it.
        v.push(match kind {
            SourceKind::Voltage => -p.response,
            SourceKind::Current => p.response,
        });
        v
    };
    // The table and the picture of the points computed, with the reason
    // they stop early, if they do.
    let write = |points: &[SweepPoint], partial: Option<&str>| -> CmdResult {
        outs.write(
            Cols {
                first,
                nodes: &names,
                last: Some(last),
            },
            points,
            &row,
            partial,
            &|t| dot_dc_fig(t, c, &source, kind, points, &row),
        )
    };
    let file = path.display().to_string();
    let table_to_stdout = output.is_none_or(|p| p.as_os_str() == "-");
    let (res, seen, broke) = run_sweep(c, &spec, tol.solver.backend(), quiet);
    let r = match res {
        Ok(r) => r,
        Err(e) => {
            let why = format!("the .dc sweep failed after {} points", seen.len());
            if !seen.is_empty() {
                write(&seen, Some(&why))?;
            }
            if to.json {
                let doc = failure_json("dc", &file, &output_name(output), &why, &e, &seen);
                emit_doc(&doc, table_to_stdout)?;
            }
            return Err(dc_failure(c, e, "the .dc sweep"));
        }
    };
    let partial = broke.then(|| format!("interrupted after {} points", r.points.len()));
    write(&r.points, partial.as_deref())?;
    if to.json {
        let mut j = summary_json("dc", &file, &output_name(output), partial.clone(), c, &r);
        j["source"] = serde_json::json!(source);
        emit_doc(&j, table_to_stdout)?;
    } else if !quiet {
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
    if let Some(p) = partial {
        return Err(Failure::Interrupted(format!(
            "{p}; the points computed so far were written, marked partial\n"
        )));
    }
    Ok(())
}
