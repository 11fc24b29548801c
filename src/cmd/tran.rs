//! `sncircuit tran`: transient simulation of the RC network.

use crate::cli::TranArgs;
use crate::cmd::op::dc_failure;
use crate::load::load;
use crate::out::{check_distinct, emit, CmdResult, Failure, Output, Polling};
use crate::plot::{Figure, TranFig};
use crate::raw::{Column, Format, Table, VarType};
use serde::Serialize;
use sncircuit_analysis::{clusters, Cluster};
use sncircuit_model::family::num;
use sncircuit_model::measure::{Kind, Measure, Probe};
use sncircuit_model::{Analysis, Circuit};
use sncircuit_solve::tran::{
    transient_stepped, ChargeBalance, Sample, Step, Stop, TranError, TranResult, TranSpec,
    TranStats,
};
use std::cell::RefCell;
use std::fmt::Write as _;
use std::ops::ControlFlow;

#[derive(Serialize)]
struct Summary<'a> {
    /// docs/output.md: the JSON schema's version.
    schema_version: u32,
    command: &'static str,
    file: String,
    /// The output file (`-` for standard output).
    output: String,
    /// Why the rows stop early (interrupted, diverged), or null.
    partial: Option<String>,
    /// What stopped the run early (docs/output.md); absent when it completed.
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<serde_json::Value>,
    /// Rows written to the output.
    rows_written: usize,
    tstart: f64,
    tstop: f64,
    final_time: f64,
    stop: &'a Stop,
    final_potentials: Vec<(&'a str, f64)>,
    clusters: Vec<NamedCluster>,
    cluster_tolerance: f64,
    agreement: bool,
    steady_state: bool,
    final_rate: f64,
    charge_initial: f64,
    charge_final: f64,
    charge_drift_relative: f64,
    initial_state: &'static str,
    stats: &'a TranStats,
    /// The table's columns after `time`, with their rawfile types.
    columns: Vec<OutColumn>,
    /// The `I(vname)` columns' values at the final time (A, SPICE sign).
    final_currents: Vec<(String, f64)>,
}

/// docs/output.md: an output column and its type (`voltage`, `current`).
#[derive(Serialize)]
struct OutColumn {
    name: String,
    #[serde(rename = "type")]
    kind: &'static str,
}

/// The columns part of the JSON summary.
struct ColumnsOut {
    columns: Vec<OutColumn>,
    final_currents: Vec<(String, f64)>,
}

#[derive(Serialize)]
struct NamedCluster {
    nodes: Vec<String>,
    value: f64,
    spread: f64,
}

fn parse_ic(c: &Circuit, items: &[String]) -> Result<Vec<(usize, f64)>, Failure> {
    let mut out = Vec::new();
    for it in items {
        let Some((n, v)) = it.split_once('=') else {
            return Err(Failure::Usage(format!(
                "error: --ic `{it}` is not node=value\n  = help: write --ic v1=20,v2=4\n"
            )));
        };
        let name = n
            .trim()
            .trim_start_matches("V(")
            .trim_start_matches("v(")
            .trim_end_matches(')');
        let Some(k) = c.node(name) else {
            return Err(Failure::Input(format!(
                "error: --ic names unknown node `{name}`\n"
            )));
        };
        let Some(x) = sncircuit_netlist::lex::spice_number(v.trim()).filter(|x| x.is_finite())
        else {
            return Err(Failure::Usage(format!(
                "error: --ic value `{v}` is not a number\n"
            )));
        };
        out.push((k, x));
    }
    Ok(out)
}

pub fn run(a: TranArgs, quiet: bool) -> CmdResult {
    // Output paths first: a typo must not cost the run.
    check_distinct(&[
        ("-o", a.output.as_deref()),
        ("--plot", a.view.plot.as_deref()),
    ])?;
    if let Some(p) = &a.view.plot {
        crate::plot::check_extension(p)?;
    }
    let mut l = load(&a.netlist, quiet)?;
    super::apply_tolerances(&mut l.circuit.options, &a.tol)?;
    let c = &l.circuit;
    let card = c.analyses.iter().find_map(|x| match x {
        Analysis::Tran {
            tstep,
            tstop,
            tstart,
            tmax,
            ..
        } => Some((*tstep, *tstop, *tstart, *tmax)),
        _ => None,
    });
    let tstop = a.tstop.or(card.map(|x| x.1)).ok_or_else(|| {
        Failure::Input(format!(
            "error: {} has no .tran card and --tstop was not given\n  = help: add `.tran 0.01 10` or pass --tstop 10\n",
            a.netlist.display()
        ))
    })?;
    if !(tstop > 0.0 && tstop.is_finite()) {
        return Err(Failure::Usage(format!(
            "error: --tstop {} must be a positive number\n",
            num(tstop)
        )));
    }
    let tstep = a.tstep.or(card.map(|x| x.0)).unwrap_or(tstop / 100.0);
    if !(tstep > 0.0 && tstep.is_finite()) || tstop / tstep > 1e8 {
        return Err(Failure::Usage(format!(
            "error: --tstep {} must be positive and give at most 10^8 points\n",
            num(tstep)
        )));
    }
    let tstart = card.map(|x| x.2).unwrap_or(0.0).min(tstop);
    let tmax = card.and_then(|x| x.3);
    if let Some(s) = a.steady {
        if !(s > 0.0) {
            return Err(Failure::Usage(format!(
                "error: --steady {} must be positive\n",
                num(s)
            )));
        }
    }
    let outs = columns(c, &a.nodes)?;
    // The sampler records the voltage columns' nodes; currents come from
    // the accepted steps (interpolated onto the rows).
    let mut record: Vec<usize> = Vec::new();
    for p in &outs {
        if let Some(k) = p.pos {
            if !record.contains(&k) {
                record.push(k);
            }
        }
    }
    let written = outs.len();
    let sources: Vec<ColSource> = outs
        .iter()
        .map(|p| match (p.current, p.pos) {
            (Some(s), _) => ColSource::Current(s),
            (None, Some(k)) => ColSource::Row(record.iter().position(|&x| x == k).unwrap_or(0)),
            (None, None) => ColSource::Row(0),
        })
        .collect();
    let currents_needed = outs.iter().any(|p| p.current.is_some());
    // Every output is opened (checked) before the work starts.
    let inputs = crate::out::inputs(&l.parsed);
    let inputs: Vec<&std::path::Path> = inputs.iter().map(|p| p.as_path()).collect();
    let out = Output::open(a.output.as_deref(), &inputs)?;
    let plot_out = match &a.view.plot {
        Some(p) => Some(Output::open(Some(p), &inputs)?),
        None => None,
    };
    let format = Format::of(a.output.as_deref(), a.view.raw_format);
    let mut cols = vec![Column::new("time", "time", VarType::Time)];
    cols.extend(outs.iter().map(|p| match p.current {
        Some(s) => Column::current(&c.vsources[s].name),
        None => Column::node(&c.nodes[p.pos.unwrap_or(0)].name),
    }));
    let mut table = Table::start(
        out,
        format,
        &format!("sncircuit tran {}", a.netlist.display()),
        "Transient Analysis",
        &cols,
    )?;
    // Initial state: .ic / --ic (nodes without one start at 0 V, as SPICE's uic),
    // otherwise the DC operating point.
    let overrides = parse_ic(c, &a.ic)?;
    let any_ic = !overrides.is_empty() || c.nodes.iter().any(|n| n.ic.is_some());
    let (initial, how) = if any_ic {
        let mut y: Vec<f64> = c.nodes.iter().map(|n| n.ic.unwrap_or(0.0)).collect();
        for (k, v) in overrides {
            y[k] = v;
        }
        (y, "initial conditions")
    } else {
        // With the waveforms at t = 0, as SPICE's transient operating point.
        let c0 = c.sources_at(0.0, tstep, tstop);
        // The progress line of a long op on a terminal, and Ctrl-C (exit
        // 130), as `sncircuit op`.
        let op = match super::op::solve_with_progress(&c0, a.tol.solver.backend(), quiet) {
            Ok(op) => op,
            Err(e) => {
                if a.json {
                    let doc = failure_json(
                        &a,
                        super::op::partial_reason(&e, "the initial operating point"),
                        super::op::error_json(&e),
                        0,
                        (tstart, tstop, f64::NAN),
                        serde_json::Value::Null,
                    );
                    emit_json(&a, &doc)?;
                }
                return Err(dc_failure(&c0, e, "the initial operating point"));
            }
        };
        (op.potentials, "DC operating point")
    };
    let spec = TranSpec {
        tstart,
        tstop,
        tstep,
        tmax,
        initial,
        record: record.clone(),
        every_step: a.steps,
        steady: a.steady,
    };
    // Rows go to the file as they are computed (memory does not grow with
    // the number of points), to the picture's buffer when --plot is given,
    // and drive the progress bar; Ctrl-C stops at the next row.
    let pb = crate::progress::bar(1000, "tran", quiet);
    let mut plot_rows: Option<(Vec<f64>, Vec<Vec<f64>>)> = plot_out
        .as_ref()
        .map(|_| (Vec::new(), vec![Vec::new(); written]));
    let mut write_error: Option<Failure> = None;
    let mut last_time = f64::NAN;
    let mut vals = Vec::with_capacity(written + 1);
    // The branch currents at the last two accepted steps (for the rows
    // between them), and `.meas`'s signals at every accepted step.
    let branch = if currents_needed || c.measures.iter().any(reads_current) {
        Some(
            sncircuit_solve::branch::BranchCurrents::new(c).map_err(|e| {
                Failure::Input(format!(
                    "error: {e}
"
                ))
            })?,
        )
    } else {
        None
    };
    let steps = RefCell::new(Accepted::new(c, branch, tstart));
    let result = {
        let _polling = Polling::start();
        let mut on_step = |s: Step<'_>| steps.borrow_mut().push(c, &s);
        let mut observe = |s: Sample<'_>| -> ControlFlow<()> {
            vals.clear();
            vals.push(s.time);
            {
                let st = steps.borrow();
                vals.extend(sources.iter().map(|src| match *src {
                    ColSource::Row(j) => s.row[j],
                    ColSource::Current(k) => st.current_at(s.time, k),
                }));
            }
            if let Err(e) = table.row(&vals) {
                write_error = Some(e);
                return ControlFlow::Break(());
            }
            last_time = s.time;
            if let Some((t, tr)) = plot_rows.as_mut() {
                t.push(s.time);
                for (k, v) in vals[1..].iter().enumerate() {
                    tr[k].push(*v);
                }
            }
            let span = (s.tstop - s.tstart).max(1e-300);
            pb.set_position(((s.time - s.tstart) / span * 1000.0).clamp(0.0, 1000.0) as u64);
            if crate::out::interrupted() {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        };
        let hook = c.measures.is_empty() && !currents_needed;
        transient_stepped(
            c,
            &spec,
            a.tol.solver.backend(),
            Some(&mut observe),
            if hook { None } else { Some(&mut on_step) },
        )
    };
    pb.finish_and_clear();
    if let Some(e) = write_error {
        return Err(e);
    }
    let draw = |plot_rows: Option<(Vec<f64>, Vec<Vec<f64>>)>, partial: Option<&str>| {
        if let (Some(o), Some((times, traces))) = (plot_out, plot_rows) {
            let mut title = format!("transient of {}", a.netlist.display());
            if let Some(p) = partial {
                title.push_str(&format!(" — partial: {p}"));
            }
            let fig = Figure::Tran(TranFig {
                title,
                times,
                names: outs
                    .iter()
                    .map(|p| match p.current {
                        Some(s) => format!("i({})", c.vsources[s].name),
                        None => c.nodes[p.pos.unwrap_or(0)].name.clone(),
                    })
                    .collect(),
                traces,
                cluster_tol: c.options.cluster_tol,
                ..TranFig::default()
            });
            crate::plot::write(o, &fig)
        } else {
            Ok(())
        }
    };
    let r = match result {
        Ok(r) => r,
        Err(e) => {
            let (kind, time, step, steps) = match &e {
                TranError::StepTooSmall { time, step, .. } => {
                    ("step-too-small", *time, *step, None)
                }
                TranError::StepLimit {
                    time, step, steps, ..
                } => ("step-limit", *time, *step, Some(*steps)),
                _ => ("failed", last_time, f64::NAN, None),
            };
            let message = e.to_string();
            let (why, msg) = match e {
                TranError::StepTooSmall {
                    time, step, detail, ..
                } => (
                    format!("timestep too small at t = {}", num(time)),
                    format!("error: the transient stopped at t = {time:.6e}: timestep too small (h = {step:.3e}, below .options delmin){detail}\n  = help: check for edges whose current is not defined there, or loosen .options reltol\n"),
                ),
                e @ TranError::StepLimit { .. } => (
                    "step limit reached".to_string(),
                    format!("error: {e}\n  = help: if the network really needs this many steps, raise .options maxsteps; otherwise loosen .options reltol or look at the named edge\n"),
                ),
                e => (
                    "the transient failed".to_string(),
                    format!("error: the transient failed: {e}\n"),
                ),
            };
            let n = table.points();
            if n > 0 {
                table.finish(Some(&why))?;
                draw(plot_rows, Some(&why))?;
            }
            if a.json {
                let doc = failure_json(
                    &a,
                    why.clone(),
                    serde_json::json!({"kind": kind, "message": message, "time": finite(time)}),
                    n,
                    (tstart, tstop, last_time),
                    serde_json::json!({
                        "rows": n,
                        "steps_attempted": steps,
                        "last_step": finite(step),
                    }),
                );
                emit_json(&a, &doc)?;
            }
            let note = if n > 0 {
                format!(
                    "  = note: the {n} rows computed up to t = {} were written to {}, marked partial\n",
                    num(last_time),
                    a.output.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "standard output".into())
                )
            } else {
                String::new()
            };
            return Err(Failure::NoConvergence(format!("{msg}{note}")));
        }
    };
    let partial = match &r.stop {
        Stop::Interrupted { time } => Some(format!("interrupted at t = {}", num(*time))),
        Stop::Diverged { time, .. } => Some(format!("diverged at t = {}", num(*time))),
        _ => None,
    };
    let steps = steps.into_inner();
    let json_cols = ColumnsOut {
        columns: cols[1..]
            .iter()
            .map(|k| OutColumn {
                name: k.csv.clone(),
                kind: k.kind.name(),
            })
            .collect(),
        final_currents: outs
            .iter()
            .filter_map(|p| p.current)
            .map(|s| (format!("I({})", c.vsources[s].name), steps.last.1[s]))
            .collect(),
    };
    let measured = steps.measure(c);
    let rows_written = table.points();
    table.finish(partial.as_deref())?;
    draw(plot_rows, partial.as_deref())?;
    let error = match &r.stop {
        Stop::Interrupted { time } => Some(serde_json::json!({
            "kind": "interrupted",
            "message": format!("interrupted (SIGINT/SIGTERM) at t = {}", num(*time)),
            "time": time,
        })),
        Stop::Diverged { time, .. } => Some(serde_json::json!({
            "kind": "diverged",
            "message": format!(
                "the network diverged at t = {} (potentials beyond ±{})",
                num(*time),
                num(c.options.divergence)
            ),
            "time": time,
        })),
        _ => None,
    };
    let mut summary = summarize(
        c,
        &a,
        &r,
        tstart,
        tstop,
        how,
        (partial.clone(), error),
        rows_written,
        json_cols,
    );
    if partial.is_some() {
        summary.0.push_str(&format!(
            "  partial: {} rows written, marked partial in the output\n",
            rows_written
        ));
    }
    let to_file = a.output.as_ref().is_some_and(|p| p.as_os_str() != "-");
    match (&a.json, to_file) {
        (true, true) => emit(None, summary.1.as_bytes())?,
        (true, false) => eprint!("{}", summary.1),
        _ => {
            if !quiet || matches!(r.stop, Stop::Diverged { .. }) {
                eprint!("{}", summary.0)
            }
        }
    }
    // Measurements, as ngspice prints them (after the summary).
    for line in &measured {
        eprintln!("{line}");
    }
    if let Stop::Interrupted { time } = &r.stop {
        return Err(Failure::Interrupted(format!(
            "interrupted at t = {}; the {rows_written} rows computed so far were written, marked partial\n",
            num(*time)
        )));
    }
    if let Stop::Diverged { time, .. } = &r.stop {
        return Err(crate::out::Failure::Diverged(format!(
            "error: the network diverged at t = {} (potentials beyond ±{}); results up to then were written\n",
            num(*time),
            num(c.options.divergence)
        )));
    }
    Ok(())
}

/// Where an output column's values come from: the sampler's row (a node
/// voltage) or the branch currents of the accepted steps.
#[derive(Debug, Clone, Copy)]
enum ColSource {
    Row(usize),
    Current(usize),
}

/// The output columns: `--nodes` (node names, `v(node)` or `i(vname)`),
/// else `.save`/`.print`, else every node in netlist order.
fn columns(c: &Circuit, nodes: &[String]) -> Result<Vec<Probe>, Failure> {
    let mut outs = Vec::new();
    for n in nodes {
        let t = n.trim();
        let inner = |prefix: char| {
            let l = t.to_ascii_lowercase();
            l.strip_prefix(prefix)
                .and_then(|r| r.strip_prefix('('))
                .and_then(|r| r.strip_suffix(')'))
                .map(|r| r.trim().to_string())
        };
        let p = if let Some(v) = inner('i') {
            match c
                .vsources
                .iter()
                .position(|s| s.name.eq_ignore_ascii_case(&v))
            {
                Some(s) => Probe::source_current(s),
                None => {
                    return Err(Failure::Input(format!(
                        "error: --nodes: no voltage source named `{v}`\n  = help: i(…) reads the current through a voltage source (i(vin) for `Vin in 0 …`)\n"
                    )))
                }
            }
        } else {
            let name = inner('v').unwrap_or_else(|| t.to_string());
            match c.node(&name) {
                Some(k) => Probe::node(k),
                None => {
                    return Err(Failure::Input(format!(
                        "error: --nodes: no node named `{name}`\n"
                    )))
                }
            }
        };
        if !outs.contains(&p) {
            outs.push(p);
        }
    }
    if outs.is_empty() {
        outs = if c.saves.is_empty() {
            (0..c.nodes.len()).map(Probe::node).collect()
        } else {
            c.saves.clone()
        };
    }
    Ok(outs)
}

/// The probes a measurement reads.
fn measure_probes(m: &Measure) -> Vec<Probe> {
    match &m.kind {
        Kind::FindAt { probe, .. } | Kind::Stat { probe, .. } => vec![*probe],
        Kind::When(c) => vec![c.probe],
        Kind::TrigTarg { trig, targ } => vec![trig.probe, targ.probe],
    }
}

fn reads_current(m: &Measure) -> bool {
    measure_probes(m).iter().any(|p| p.current.is_some())
}

/// A signal `.meas` reads: a node voltage or a source current.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Signal {
    Node(usize),
    Current(usize),
}

/// What the accepted steps leave behind: the branch currents at the last
/// two (for interpolating the rows between them), and the `.meas` signals at
/// every accepted point from `tstart` on (only the nodes and currents the
/// cards read).
struct Accepted {
    branch: Option<sncircuit_solve::branch::BranchCurrents>,
    /// (time, currents) at the previous and the last accepted step.
    prev: (f64, Vec<f64>),
    last: (f64, Vec<f64>),
    signals: Vec<Signal>,
    tstart: f64,
    times: Vec<f64>,
    values: Vec<Vec<f64>>,
}

impl Accepted {
    fn new(
        c: &Circuit,
        branch: Option<sncircuit_solve::branch::BranchCurrents>,
        tstart: f64,
    ) -> Accepted {
        let mut signals = Vec::new();
        for m in &c.measures {
            for p in measure_probes(m) {
                let s = match p.current {
                    Some(s) => vec![Signal::Current(s)],
                    None => [p.pos, p.neg]
                        .into_iter()
                        .flatten()
                        .map(Signal::Node)
                        .collect(),
                };
                for x in s {
                    if !signals.contains(&x) {
                        signals.push(x);
                    }
                }
            }
        }
        let nv = c.vsources.len();
        Accepted {
            branch,
            prev: (f64::NAN, vec![0.0; nv]),
            last: (f64::NAN, vec![0.0; nv]),
            values: vec![Vec::new(); signals.len()],
            signals,
            tstart,
            times: Vec::new(),
        }
    }

    /// Takes an accepted step: its branch currents, and the measured
    /// signals when it is inside the run's output window.
    fn push(&mut self, c: &Circuit, s: &Step<'_>) {
        if let Some(b) = self.branch.as_mut() {
            std::mem::swap(&mut self.prev, &mut self.last);
            self.last.0 = s.time;
            b.compute(c, s.potentials, s.rates, s.isources, &mut self.last.1);
        }
        if self.signals.is_empty() || s.time < self.tstart * (1.0 - 1e-12) {
            return;
        }
        self.times.push(s.time);
        for (sig, col) in self.signals.iter().zip(&mut self.values) {
            col.push(match *sig {
                Signal::Node(k) => s.potentials[k],
                Signal::Current(k) => self.last.1[k],
            });
        }
    }

    /// Source `k`'s current at `t` (inside the last accepted step),
    /// linear between the step's ends as ngspice's vectors are.
    fn current_at(&self, t: f64, k: usize) -> f64 {
        let ((t0, i0), (t1, i1)) = (&self.prev, &self.last);
        if !(t < *t1) || !(t1 > t0) || t0.is_nan() {
            return i1[k];
        }
        let w = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
        i0[k] + (i1[k] - i0[k]) * w
    }

    /// Evaluates the `.meas` cards on the accepted points: one line each.
    fn measure(self, c: &Circuit) -> Vec<String> {
        let col = |x: Signal| -> Option<&Vec<f64>> {
            self.signals
                .iter()
                .position(|&s| s == x)
                .map(|j| &self.values[j])
        };
        let zero = vec![0.0; self.times.len()];
        c.measures
            .iter()
            .map(|m| {
                let signal = |p: &Probe| -> Vec<f64> {
                    if let Some(s) = p.current {
                        return col(Signal::Current(s)).unwrap_or(&zero).clone();
                    }
                    let a = p.pos.and_then(|k| col(Signal::Node(k))).unwrap_or(&zero);
                    let b = p.neg.and_then(|k| col(Signal::Node(k))).unwrap_or(&zero);
                    a.iter().zip(b).map(|(x, y)| x - y).collect()
                };
                match m.evaluate(&self.times, &signal) {
                    Ok(v) => v.line(),
                    Err(why) => format!("{:<20}=  failed: {why}", m.name),
                }
            })
            .collect()
    }
}

#[allow(clippy::too_many_arguments)]
fn summarize(
    c: &Circuit,
    a: &TranArgs,
    r: &TranResult,
    tstart: f64,
    tstop: f64,
    how: &'static str,
    (partial, error): (Option<String>, Option<serde_json::Value>),
    rows_written: usize,
    cols: ColumnsOut,
) -> (String, String) {
    let tol = c.options.cluster_tol;
    let cl: Vec<Cluster> = clusters(&r.final_potentials, tol);
    let steady = r.steady_state(a.steady);
    let ChargeBalance { drift, conserved } = r.charge_balance(c);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "transient of {}: t = {} → {} ({}), from the {how}",
        a.netlist.display(),
        num(tstart),
        num(r.final_time),
        match &r.stop {
            Stop::Completed => "completed".to_string(),
            Stop::SteadyState { time } => format!("steady state at t = {}", num(*time)),
            Stop::Diverged { time, .. } => format!("DIVERGED at t = {}", num(*time)),
            Stop::Interrupted { time } => format!("INTERRUPTED at t = {}", num(*time)),
        }
    );
    let st = &r.stats;
    let _ = writeln!(
        s,
        "  steps {} accepted, {} rejected (h from {} to {}), {} Newton iterations, {} factorizations",
        st.accepted,
        st.rejected,
        num(st.smallest_step),
        num(st.largest_step),
        st.newton_iterations,
        st.factorizations
    );
    if let Stop::Diverged { nodes, .. } = &r.stop {
        let names: Vec<String> = nodes
            .iter()
            .take(10)
            .map(|&k| format!("{} ({:.3e})", c.nodes[k].name, r.final_potentials[k]))
            .collect();
        let _ = writeln!(
            s,
            "  diverging nodes: {}{}",
            names.join(", "),
            if nodes.len() > 10 { ", …" } else { "" }
        );
    }
    let _ = writeln!(
        s,
        "  clusters (|Δy| ≤ {} V): {}{}",
        num(tol),
        cl.len(),
        if cl.len() == 1 { " — agreement" } else { "" }
    );
    for k in cl.iter().take(20) {
        let names: Vec<&str> = k
            .nodes
            .iter()
            .take(12)
            .map(|&i| c.nodes[i].name.as_str())
            .collect();
        let _ = writeln!(
            s,
            "    {:>14.8} {{{}{}}}",
            k.value + 0.0,
            names.join(", "),
            if k.nodes.len() > 12 { ", …" } else { "" }
        );
    }
    if cl.len() > 20 {
        let _ = writeln!(s, "    … and {} more", cl.len() - 20);
    }
    let _ = writeln!(
        s,
        "  steady state: {} (max |dy/dt| = {:.3e} V/s at the end)",
        if steady { "reached" } else { "not reached" },
        r.final_rate
    );
    let _ = writeln!(
        s,
        "  charge Σ C·y: {} → {} ({} {:.2e} relative{})",
        num(r.charge_initial),
        num(r.charge_final),
        if conserved { "drift" } else { "change" },
        drift,
        if conserved {
            ""
        } else {
            "; not conserved: sources or edges to ground exchange charge with ground"
        }
    );
    if c.nodes.len() <= 12 {
        let fp: Vec<String> = c
            .nodes
            .iter()
            .zip(&r.final_potentials)
            .map(|(n, v)| format!("{}={:.8}", n.name, v + 0.0))
            .collect();
        let _ = writeln!(s, "  final: {}", fp.join(" "));
    }
    let j = Summary {
        schema_version: crate::out::SCHEMA_VERSION,
        command: "tran",
        file: a.netlist.display().to_string(),
        output: a
            .output
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_else(|| "-".into()),
        partial,
        error,
        rows_written,
        tstart,
        tstop,
        final_time: r.final_time,
        stop: &r.stop,
        final_potentials: c
            .nodes
            .iter()
            .map(|n| n.name.as_str())
            .zip(r.final_potentials.iter().copied())
            .collect(),
        clusters: cl
            .iter()
            .map(|k| NamedCluster {
                nodes: k.nodes.iter().map(|&i| c.nodes[i].name.clone()).collect(),
                value: k.value,
                spread: k.spread,
            })
            .collect(),
        cluster_tolerance: tol,
        agreement: cl.len() == 1,
        steady_state: steady,
        final_rate: r.final_rate,
        charge_initial: r.charge_initial,
        charge_final: r.charge_final,
        charge_drift_relative: drift,
        initial_state: how,
        stats: &r.stats,
        columns: cols.columns,
        final_currents: cols.final_currents,
    };
    let mut js = serde_json::to_string_pretty(&j).expect("serialisable");
    js.push('\n');
    (s, js)
}

/// A number for JSON: null when not finite (serde_json writes NaN as null
/// anyway; this makes it explicit).
fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// The JSON document of a transient that failed (docs/output.md): the
/// summary's identifying fields, `partial` (why), `error` (`kind`,
/// `message`, `time`), the rows written and the counters known so far.
fn failure_json(
    a: &TranArgs,
    partial: String,
    error: serde_json::Value,
    rows_written: usize,
    (tstart, tstop, final_time): (f64, f64, f64),
    stats: serde_json::Value,
) -> serde_json::Value {
    serde_json::json!({
        "schema_version": crate::out::SCHEMA_VERSION,
        "command": "tran",
        "file": a.netlist.display().to_string(),
        "output": a.output.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "-".into()),
        "partial": partial,
        "error": error,
        "rows_written": rows_written,
        "tstart": tstart,
        "tstop": tstop,
        "final_time": finite(final_time),
        "stats": stats,
    })
}

/// Writes a JSON document where the summary goes: standard output when the
/// table goes to a file, else standard error.
fn emit_json(a: &TranArgs, doc: &serde_json::Value) -> CmdResult {
    let mut t = serde_json::to_string_pretty(doc).expect("serialisable");
    t.push('\n');
    if a.output.as_ref().is_some_and(|p| p.as_os_str() != "-") {
        emit(None, t.as_bytes())
    } else {
        eprint!("{t}");
        Ok(())
    }
}
