//! `sncircuit analyze`: the paper's theorems applied to a netlist, with the
//! evidence, and optionally checked against a transient (`--simulate`).

use crate::cli::AnalyzeArgs;
use crate::load::load;
use crate::out::{emit, CmdResult, Failure, Output};
use crate::plot::{CriterionFig, Figure};
use serde::Serialize;
use sncircuit_analysis::simulate::{simulate, Observation, Outcome, SimConfig};
use sncircuit_analysis::{analyze, text, Config, Report};
use sncircuit_solve::tran::TranError;

#[derive(Serialize)]
struct Json<'a> {
    file: String,
    #[serde(flatten)]
    report: &'a Report,
    simulation: Option<&'a Observation>,
}

pub fn run(a: AnalyzeArgs, quiet: bool) -> CmdResult {
    if !(a.range > 0.0 && a.range.is_finite()) {
        return Err(Failure::Usage(format!(
            "error: --range {} must be a positive number\n  = help: e.g. --range 100 samples ζ on [-100, 100]\n",
            a.range
        )));
    }
    if !(3..=1_000_001).contains(&a.points) {
        return Err(Failure::Usage(format!(
            "error: --points {} must be between 3 and 10^6\n",
            a.points
        )));
    }
    if let Some(t) = a.zero_tol {
        if !(t > 0.0 && t.is_finite()) {
            return Err(Failure::Usage(format!(
                "error: --zero-tol {t} must be a positive number\n"
            )));
        }
    }
    if !(a.tstop > 0.0 && a.tstop.is_finite()) {
        return Err(Failure::Usage(format!(
            "error: --tstop {} must be a positive number\n",
            a.tstop
        )));
    }
    if !(a.steady > 0.0 && a.steady.is_finite()) {
        return Err(Failure::Usage(format!(
            "error: --steady {} must be a positive number\n",
            a.steady
        )));
    }
    let pair = match &a.pair {
        None => None,
        Some(p) => match p.split_once(',') {
            Some((x, y)) if !x.trim().is_empty() && !y.trim().is_empty() => {
                Some((x.trim().to_string(), y.trim().to_string()))
            }
            _ => {
                return Err(Failure::Usage(format!(
                    "error: --pair `{p}` is not two node names\n  = help: write --pair v1,v2\n"
                )))
            }
        },
    };
    let mut l = load(&a.netlist, quiet)?;
    super::apply_tolerances(&mut l.circuit.options, &a.tol)?;
    let c = &l.circuit;
    // The picture's path is checked before the work (docs/output.md).
    let inputs = crate::out::inputs(&l.parsed);
    let inputs: Vec<&std::path::Path> = inputs.iter().map(|p| p.as_path()).collect();
    let plot_out = match &a.plot {
        Some(p) => Some(Output::open(Some(p), &inputs)?),
        None => None,
    };
    let cfg = Config {
        range: a.range,
        points: a.points,
        pair,
        zero_tol: a.zero_tol,
        backend: a.tol.solver.backend(),
    };
    let report = analyze(c, &cfg).map_err(|m| {
        Failure::Input(format!(
            "error: {m}\n  = help: `sncircuit check {}` lists the nodes\n",
            a.netlist.display()
        ))
    })?;
    if let Some(o) = plot_out {
        let Some(att) = report.attackers.iter().find(|x| !x.samples.is_empty()) else {
            return Err(Failure::Input(format!(
                "error: --plot: `{}` has no non-strictly-positive edge with an equivalent edge function, so Theorem 2 has no criterion to draw\n  = help: the report without --plot says why\n",
                a.netlist.display()
            )));
        };
        let fig = Figure::Criterion(CriterionFig {
            title: format!(
                "Theorem 2 for {} in {} ({})",
                att.edge,
                a.netlist.display(),
                report.verdict.name()
            ),
            zeta: att.samples.iter().map(|s| s.zeta).collect(),
            psibar: att.samples.iter().map(|s| s.psi_bar).collect(),
            psik: att.samples.iter().map(|s| s.psi_hat).collect(),
            psibar_label: format!("ψ_eq between {} and {} without {}", att.p, att.q, att.edge),
            edge_label: att.edge.clone(),
        });
        crate::plot::write(o, &fig)?;
    }
    let obs = if a.simulate {
        let sc = SimConfig {
            tstop: a.tstop,
            steady: a.steady,
            backend: a.tol.solver.backend(),
        };
        match simulate(c, &report, &sc) {
            Ok(o) => Some(o),
            Err(TranError::StepTooSmall {
                time, step, detail, ..
            }) => {
                return Err(Failure::NoConvergence(format!(
                    "error: the simulation stopped at t = {time:e}: timestep too small (h = {step:e}){detail}\n  = help: the analysis itself ran; drop --simulate, or loosen .options reltol\n"
                )))
            }
            Err(e) => {
                return Err(Failure::NoConvergence(format!(
                    "error: the simulation failed: {e}\n"
                )))
            }
        }
    } else {
        None
    };
    let file = a.netlist.display().to_string();
    let bytes = if a.json {
        let j = Json {
            file: file.clone(),
            report: &report,
            simulation: obs.as_ref(),
        };
        let mut s = serde_json::to_string_pretty(&j).map_err(|e| {
            Failure::NoConvergence(format!(
                "error: the report is not representable as JSON: {e}\n"
            ))
        })?;
        s.push('\n');
        s
    } else {
        text::render(&file, &report, obs.as_ref())
    };
    emit(a.output.as_deref(), bytes.as_bytes())?;
    if let Some(o) = &obs {
        if o.outcome == Outcome::Diverged {
            return Err(Failure::Diverged(format!(
                "error: the simulated network diverged at t = {} (potentials beyond ±{}); the report was written\n",
                sncircuit_model::family::num(o.time),
                sncircuit_model::family::num(c.options.divergence)
            )));
        }
    }
    Ok(())
}
