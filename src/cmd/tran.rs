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
use sncircuit_model::{Analysis, Circuit};
use sncircuit_solve::tran::{
    transient_observed, ChargeBalance, Sample, Stop, TranError, TranResult, TranSpec, TranStats,
};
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
    let mut record = Vec::new();
    for n in &a.nodes {
        match c.node(n) {
            Some(k) => record.push(k),
            None => {
                return Err(Failure::Input(format!(
                    "error: --nodes: no node named `{n}`\n"
                )))
            }
        }
    }
    if record.is_empty() {
        // `.save`/`.print` choose the columns when --nodes does not.
        record = if c.saves.is_empty() {
            (0..c.nodes.len()).collect()
        } else {
            c.saves.clone()
        };
    }
    // `.meas` may need nodes that are not written: recorded after them.
    let written = record.len();
    for m in &c.measures {
        for k in measure_nodes(m) {
            if !record.contains(&k) {
                record.push(k);
            }
        }
    }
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
    cols.extend(
        record[..written]
            .iter()
            .map(|&k| Column::node(&c.nodes[k].name)),
    );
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
        let op = match sncircuit_solve::op::operating_point(&c0, a.tol.solver.backend()) {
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
    // `.meas` reads every recorded sample (kept only when there are cards).
    let mut meas_samples: (Vec<f64>, Vec<Vec<f64>>) = (Vec::new(), Vec::new());
    let result = {
        let _polling = Polling::start();
        let mut observe = |s: Sample<'_>| -> ControlFlow<()> {
            vals.clear();
            vals.push(s.time);
            vals.extend_from_slice(&s.row[..written]);
            if !c.measures.is_empty() {
                meas_samples.0.push(s.time);
                meas_samples.1.push(s.row.to_vec());
            }
            if let Err(e) = table.row(&vals) {
                write_error = Some(e);
                return ControlFlow::Break(());
            }
            last_time = s.time;
            if let Some((t, tr)) = plot_rows.as_mut() {
                t.push(s.time);
                for (k, v) in s.row[..written].iter().enumerate() {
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
        transient_observed(c, &spec, a.tol.solver.backend(), Some(&mut observe))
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
                names: record[..written]
                    .iter()
                    .map(|&k| c.nodes[k].name.clone())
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
    let measured = measure(c, &record, &meas_samples.0, &meas_samples.1);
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

/// The nodes a measurement reads.
fn measure_nodes(m: &sncircuit_model::measure::Measure) -> Vec<usize> {
    use sncircuit_model::measure::{Kind, Probe};
    let p = |p: &Probe| [p.pos, p.neg].into_iter().flatten().collect::<Vec<usize>>();
    match &m.kind {
        Kind::FindAt { probe, .. } | Kind::Stat { probe, .. } => p(probe),
        Kind::When(c) => p(&c.probe),
        Kind::TrigTarg { trig, targ } => [p(&trig.probe), p(&targ.probe)].concat(),
    }
}

/// Evaluates the `.meas` cards on the recorded samples: one line each.
fn measure(c: &Circuit, record: &[usize], times: &[f64], rows: &[Vec<f64>]) -> Vec<String> {
    let col = |k: Option<usize>| -> Vec<f64> {
        match k.and_then(|k| record.iter().position(|&x| x == k)) {
            Some(j) => rows.iter().map(|row| row[j]).collect(),
            None => vec![0.0; times.len()],
        }
    };
    c.measures
        .iter()
        .map(|m| {
            let signal = |p: &sncircuit_model::measure::Probe| -> Vec<f64> {
                let (a, b) = (col(p.pos), col(p.neg));
                a.iter().zip(&b).map(|(x, y)| x - y).collect()
            };
            match m.evaluate(times, &signal) {
                Ok(v) => v.line(),
                Err(why) => format!("{:<20}=  failed: {why}", m.name),
            }
        })
        .collect()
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
