//! `--simulate`: the transient from `.ic` to steady state (or divergence),
//! and the observation set beside the prediction.

use crate::clusters;
use crate::theory::{initial_state, Report, VerdictKind};
use sncircuit_model::Circuit;
use sncircuit_solve::linsys::BackendChoice;
use sncircuit_solve::tran::{transient, Stop, TranError, TranSpec};

#[derive(Debug, Clone)]
pub struct SimConfig {
    /// Longest simulated time.
    pub tstop: f64,
    /// Steady state: ‖ẏ‖∞ below this (V/s) over three accepted steps.
    pub steady: f64,
    pub backend: BackendChoice,
}

impl Default for SimConfig {
    fn default() -> SimConfig {
        SimConfig {
            tstop: 1e4,
            steady: 1e-9,
            backend: BackendChoice::Auto,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    SteadyState,
    Diverged,
    /// tstop reached while still moving.
    NotSteady,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct NamedCluster {
    pub nodes: Vec<String>,
    pub value: f64,
    pub spread: f64,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct Observation {
    pub outcome: Outcome,
    /// Time of steady state, of divergence, or tstop.
    pub time: f64,
    pub final_rate: f64,
    pub cluster_tolerance: f64,
    pub clusters: Vec<NamedCluster>,
    /// Final tension of each non-strictly-positive edge.
    pub attacker_tensions: Vec<(String, f64)>,
    pub charge_drift_relative: f64,
    pub diverging_nodes: Vec<String>,
    /// The observation is what the verdict allows.
    pub consistent: bool,
    pub comparison: String,
}

/// Runs the transient and compares it with `report`.
pub fn simulate(c: &Circuit, report: &Report, cfg: &SimConfig) -> Result<Observation, TranError> {
    let (y0, _) = initial_state(c);
    let spec = TranSpec {
        tstart: 0.0,
        tstop: cfg.tstop,
        tstep: cfg.tstop / 100.0,
        tmax: None,
        initial: y0,
        record: vec![],
        every_step: false,
        steady: Some(cfg.steady),
    };
    let r = transient(c, &spec, cfg.backend)?;
    let (outcome, time, diverging) = match &r.stop {
        Stop::SteadyState { time } => (Outcome::SteadyState, *time, vec![]),
        Stop::Diverged { time, nodes } => (
            Outcome::Diverged,
            *time,
            nodes
                .iter()
                .take(10)
                .map(|&k| c.nodes[k].name.clone())
                .collect(),
        ),
        Stop::Completed | Stop::Interrupted { .. } => (Outcome::NotSteady, r.final_time, vec![]),
    };
    let tol = c.options.cluster_tol;
    let cl: Vec<NamedCluster> = if outcome == Outcome::Diverged {
        vec![]
    } else {
        clusters(&r.final_potentials, tol)
            .into_iter()
            .map(|k| NamedCluster {
                nodes: k.nodes.iter().map(|&i| c.nodes[i].name.clone()).collect(),
                value: k.value + 0.0,
                spread: k.spread,
            })
            .collect()
    };
    let pot = |t: sncircuit_model::Term| t.node().map(|i| r.final_potentials[i]).unwrap_or(0.0);
    let attacker_tensions = report
        .attackers
        .iter()
        .filter_map(|a| {
            let k = c.edge(&a.edge)?;
            Some((a.edge.clone(), pot(c.edges[k].a) - pot(c.edges[k].b) + 0.0))
        })
        .collect();
    let n = cl.len();
    let (consistent, comparison) = match (report.verdict, outcome) {
        (_, Outcome::NotSteady) => (
            false,
            format!(
                "not at steady state by t = {} (max |dy/dt| = {:.3e} V/s): no comparison; raise --tstop",
                crate::edge::fmt(r.final_time),
                r.final_rate
            ),
        ),
        (VerdictKind::Agreement, Outcome::SteadyState) => {
            let pred = report.predicted_agreement_value.unwrap_or(f64::NAN);
            let ok = n == 1 && (cl[0].value - pred).abs() <= 1e-6 * (1.0 + pred.abs());
            (
                ok,
                if ok {
                    format!("agreement at {:.8} as predicted ({:.8})", cl[0].value, pred)
                } else {
                    format!("MISMATCH: predicted agreement at {pred:.8}, observed {n} clusters")
                },
            )
        }
        (VerdictKind::Agreement | VerdictKind::Convergence, Outcome::Diverged) => {
            (false, "MISMATCH: predicted convergence, observed divergence".to_string())
        }
        (VerdictKind::Convergence, Outcome::SteadyState) => {
            let ok = report.possible_cluster_counts.contains(&n);
            (
                ok,
                if ok {
                    format!("converged to {n} cluster(s), a count the verdict allows")
                } else {
                    format!(
                        "MISMATCH: {n} clusters, allowed {:?}",
                        report.possible_cluster_counts
                    )
                },
            )
        }
        (VerdictKind::NotGuaranteed | VerdictKind::NoVerdict, Outcome::Diverged) => (
            true,
            "diverged: the theory did not guarantee convergence".to_string(),
        ),
        (VerdictKind::NotGuaranteed | VerdictKind::NoVerdict, Outcome::SteadyState) => (
            true,
            format!("converged to {n} cluster(s); the theory did not guarantee it either way"),
        ),
    };
    Ok(Observation {
        outcome,
        time,
        final_rate: r.final_rate,
        cluster_tolerance: tol,
        clusters: cl,
        attacker_tensions,
        charge_drift_relative: r.charge_drift(c),
        diverging_nodes: diverging,
        consistent,
        comparison,
    })
}
