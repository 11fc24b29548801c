//! `sncircuit tran`: transient simulation of the RC network.

use crate::cli::TranArgs;
use crate::cmd::op::dc_failure;
use crate::load::load;
use crate::out::{emit, CmdResult, Failure};
use serde::Serialize;
use sncircuit_analysis::{clusters, Cluster};
use sncircuit_model::family::num;
use sncircuit_model::{Analysis, Circuit};
use sncircuit_solve::tran::{transient, Stop, TranError, TranResult, TranSpec, TranStats};
use std::fmt::Write as _;

#[derive(Serialize)]
struct Summary<'a> {
    file: String,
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
            "error: --tstop {tstop} must be a positive number\n"
        )));
    }
    let tstep = a.tstep.or(card.map(|x| x.0)).unwrap_or(tstop / 100.0);
    if !(tstep > 0.0 && tstep.is_finite()) || tstop / tstep > 1e8 {
        return Err(Failure::Usage(format!(
            "error: --tstep {tstep} must be positive and give at most 10^8 points\n"
        )));
    }
    let tstart = card.map(|x| x.2).unwrap_or(0.0).min(tstop);
    let tmax = card.and_then(|x| x.3);
    if let Some(s) = a.steady {
        if !(s > 0.0) {
            return Err(Failure::Usage(format!(
                "error: --steady {s} must be positive\n"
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
        let op = sncircuit_solve::op::operating_point(&c0, a.tol.solver.backend())
            .map_err(|e| dc_failure(&c0, e, "the initial operating point"))?;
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
    let mut r = match transient(c, &spec, a.tol.solver.backend()) {
        Ok(r) => r,
        Err(TranError::StepTooSmall { time, step, detail }) => {
            return Err(Failure::NoConvergence(format!(
                "error: the transient stopped at t = {time:e}: timestep too small (h = {step:e}){detail}\n  = help: check for edges whose current is not defined there, or loosen .options reltol\n"
            )))
        }
        Err(e) => return Err(Failure::NoConvergence(format!("error: the transient failed: {e}\n"))),
    };
    let measured = measure(c, &record, &r);
    for row in r.rows.iter_mut() {
        row.truncate(written);
    }
    record.truncate(written);
    let csv = to_csv(c, &record, &r);
    let summary = summarize(c, &a, &r, tstart, tstop, how);
    emit(a.output.as_deref(), &csv)?;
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
fn measure(c: &Circuit, record: &[usize], r: &TranResult) -> Vec<String> {
    let col = |k: Option<usize>| -> Vec<f64> {
        match k.and_then(|k| record.iter().position(|&x| x == k)) {
            Some(j) => r.rows.iter().map(|row| row[j]).collect(),
            None => vec![0.0; r.times.len()],
        }
    };
    c.measures
        .iter()
        .map(|m| {
            let signal = |p: &sncircuit_model::measure::Probe| -> Vec<f64> {
                let (a, b) = (col(p.pos), col(p.neg));
                a.iter().zip(&b).map(|(x, y)| x - y).collect()
            };
            match m.evaluate(&r.times, &signal) {
                Ok(v) => v.line(),
                Err(why) => format!("{:<20}=  failed: {why}", m.name),
            }
        })
        .collect()
}

fn to_csv(c: &Circuit, record: &[usize], r: &TranResult) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut head = vec!["time".to_string()];
    head.extend(record.iter().map(|&k| format!("V({})", c.nodes[k].name)));
    w.write_record(&head).expect("in-memory");
    for (t, row) in r.times.iter().zip(&r.rows) {
        let mut rec = Vec::with_capacity(row.len() + 1);
        rec.push(num(*t));
        rec.extend(row.iter().map(|v| num(*v)));
        w.write_record(&rec).expect("in-memory");
    }
    w.into_inner().expect("in-memory")
}

fn summarize(
    c: &Circuit,
    a: &TranArgs,
    r: &TranResult,
    tstart: f64,
    tstop: f64,
    how: &'static str,
) -> (String, String) {
    let tol = c.options.cluster_tol;
    let cl: Vec<Cluster> = clusters(&r.final_potentials, tol);
    let scale = r
        .final_potentials
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let steady = match a.steady {
        Some(t) => r.final_rate < t,
        None => r.final_rate <= 1e-6 * (1.0 + scale),
    };
    let drift = r.charge_drift(c);
    // Σ C·y is invariant only when nothing connects to ground.
    let conserved = c.vsources.is_empty()
        && c.isources.is_empty()
        && c.edges
            .iter()
            .all(|e| e.a != sncircuit_model::Term::Ground && e.b != sncircuit_model::Term::Ground);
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
        file: a.netlist.display().to_string(),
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
