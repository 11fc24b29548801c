//! DC sweeps: the paper's Algorithm 1 (a voltage source ζ between two
//! terminals, the flow μ̄(ζ) into the two-terminal network at each sample)
//! and `.dc` sweeps of an existing source.
//!
//! Networks of monotone edges have a unique operating point for every ζ
//! (paper: the existence proposition), so the sweep is natural-parameter
//! continuation: a tangent predictor from the last point (one solve with the
//! factorisation already at hand), then hybrid Newton reusing that
//! factorisation while it contracts; a point that fails is approached in
//! halved steps. When some edge is not monotone the terminal relation may
//! fold (several μ for one ζ): the sweep then follows the solution curve by
//! pseudo-arclength continuation, reports the folds, and samples the curve
//! where it crosses the requested ζ values on every branch.

use crate::linsys::BackendChoice;
use crate::newton::{evaluate, factor, hybrid, Extra, HybridOpts, Report};
use crate::op::{Dc, DcError, OpSolution, Strategy};
use crate::system::SweepParam;
use sncircuit_model::family::num;
use sncircuit_model::{Circuit, Source, Term};

/// What to sweep.
#[derive(Debug, Clone)]
pub struct SweepSpec {
    pub param: SweepParam,
    pub values: Vec<f64>,
    /// Node potentials to record at each point.
    pub record: Vec<usize>,
}

/// One output sample.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SweepPoint {
    /// The swept value (ζ for Algorithm 1).
    pub value: f64,
    /// For a voltage-source parameter: the current delivered by the source
    /// into the network at its + terminal (μ̄ for Algorithm 1). For a
    /// current source: the voltage across it (+ minus −).
    pub response: f64,
    pub recorded: Vec<f64>,
    /// Branch number: increases by one at each fold.
    pub branch: usize,
    pub iterations: usize,
    pub factorizations: usize,
    /// The acceptance test at this point ([`crate::verify`]): the worst
    /// normalised KCL residual |Σ i| / (reltol·max|i| + abstol) over nodes,
    /// or branch error over edges; at most 1.
    pub kcl: f64,
    /// max |KCL residual| (A) over the nodes at this point.
    pub residual_abs: f64,
}

/// A turning point of the terminal relation.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Fold {
    pub value: f64,
    pub response: f64,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct SweepResult {
    pub points: Vec<SweepPoint>,
    pub folds: Vec<Fold>,
    /// Whether arclength continuation was used.
    pub arclength: bool,
    pub newton_iterations: usize,
    pub factorizations: usize,
    /// Points that needed step refinement or a full operating-point solve.
    pub refined_points: usize,
    pub first: OpSolution,
    /// max |KCL residual| (A) over the points and nodes, recomputed at each
    /// accepted point.
    pub max_residual: f64,
    /// max over the points of [`SweepPoint::kcl`].
    pub max_normalized_residual: f64,
    /// Where arclength continuation stalled and crossed from the first value
    /// to the second with Newton at fixed ζ (a fold in between would not
    /// have been traced).
    pub jumps: Vec<(f64, f64)>,
}

impl SweepResult {
    pub fn factorizations_per_point(&self) -> f64 {
        self.factorizations as f64 / self.points.len().max(1) as f64
    }
    pub fn iterations_per_point(&self) -> f64 {
        self.newton_iterations as f64 / self.points.len().max(1) as f64
    }
}

/// The circuit for Algorithm 1: `c` without `without`, plus an ideal voltage
/// source `vsweep` from `p` (+) to `q` (−). Returns the circuit and the index
/// of the new source.
pub fn two_terminal(
    c: &Circuit,
    p: &str,
    q: &str,
    without: &[String],
) -> Result<(Circuit, usize), String> {
    let mut c = c.without_edges(without)?;
    let tp = c.term(p).ok_or_else(|| unknown_node(&c, p))?;
    let tq = c.term(q).ok_or_else(|| unknown_node(&c, q))?;
    if tp == tq {
        return Err(format!("the terminals `{p}` and `{q}` are the same node"));
    }
    c.analyses.clear();
    c.vsources.push(Source {
        name: "vsweep".into(),
        pos: tp,
        neg: tq,
        value: 0.0,
        span: Default::default(),
    });
    Ok((c.clone(), c.vsources.len() - 1))
}

fn unknown_node(c: &Circuit, n: &str) -> String {
    let names: Vec<&str> = c.nodes.iter().map(|x| x.name.as_str()).collect();
    match sncircuit_model::netlist::suggest(&n.to_ascii_lowercase(), &names) {
        Some(s) => format!("no node named `{n}` (did you mean `{s}`?)"),
        None => format!("no node named `{n}`"),
    }
}

/// The response at the current solution.
fn response(dc: &Dc, p: SweepParam, flows: &[f64], y: &[f64], c: &Circuit) -> f64 {
    match p {
        SweepParam::VSource(i) => dc.sys.source_currents(flows)[i],
        SweepParam::ISource(i) => {
            let s = &c.isources[i];
            let pot = |t: Term| t.node().map(|k| y[k]).unwrap_or(0.0);
            pot(s.pos) - pot(s.neg)
        }
    }
}

/// The observer of [`sweep_observed`]: called with every output point as
/// it is computed; `Break` ends the sweep early (Ctrl-C), returning the
/// points so far.
pub type PointObserver<'o> = &'o mut dyn FnMut(&SweepPoint) -> std::ops::ControlFlow<()>;

/// Calls the observer; true when it asked to stop.
fn notify(observe: &mut Option<PointObserver<'_>>, p: Option<&SweepPoint>) -> bool {
    match (observe.as_mut(), p) {
        (Some(f), Some(p)) => f(p).is_break(),
        _ => false,
    }
}

/// Runs a sweep.
pub fn sweep(
    c: &Circuit,
    spec: &SweepSpec,
    backend: BackendChoice,
) -> Result<SweepResult, DcError> {
    sweep_observed(c, spec, backend, None)
}

/// Runs a sweep, showing each point to `observe` as it is computed (the
/// points are still returned). A failure after some points returns the
/// error; the observer has seen the points before it.
pub fn sweep_observed(
    c: &Circuit,
    spec: &SweepSpec,
    backend: BackendChoice,
    observe: Option<PointObserver<'_>>,
) -> Result<SweepResult, DcError> {
    let prefer: Vec<usize> = match spec.param {
        SweepParam::VSource(i) => c.vsources[i].neg.node().into_iter().collect(),
        SweepParam::ISource(_) => vec![],
    };
    let mut dc = Dc::new(c, &prefer, backend)?;
    if spec.values.is_empty() {
        return Err(DcError::NoConvergence(Box::new(crate::op::Failure {
            message: "the sweep has no points".into(),
            residual_abs: 0.0,
            worst_nodes: vec![],
            worst_edges: vec![],
            attempts: vec![],
        })));
    }
    dc.sys.set_param(spec.param, spec.values[0]);
    let first = dc.solve()?;
    if dc.edges.all_monotone {
        natural(c, &mut dc, spec, first, observe)
    } else {
        arclength(c, &mut dc, spec, first, observe)
    }
}

fn record_point(
    c: &Circuit,
    dc: &mut Dc,
    spec: &SweepSpec,
    value: f64,
    branch: usize,
    iters: usize,
    facts: usize,
) -> SweepPoint {
    let k = dc.check_state();
    let w = &dc.work;
    SweepPoint {
        value,
        response: response(dc, spec.param, &w.i, &w.y, c),
        recorded: spec.record.iter().map(|&n| w.y[n]).collect(),
        branch,
        iterations: iters,
        factorizations: facts,
        kcl: k.worst_normalized.max(k.branch_normalized),
        residual_abs: k.residual_abs,
    }
}

/// Whether a continuation run converged to a state that passes the
/// acceptance test ([`Dc::check_state`]).
fn accepted(dc: &mut Dc, r: &Report) -> bool {
    r.converged && dc.check_state().ok()
}

/// The result's summary residuals from its points.
fn finish(mut r: SweepResult) -> SweepResult {
    r.max_residual = r.points.iter().map(|p| p.residual_abs).fold(0.0, f64::max);
    r.max_normalized_residual = r.points.iter().map(|p| p.kcl).fold(0.0, f64::max);
    r
}

fn natural(
    c: &Circuit,
    dc: &mut Dc,
    spec: &SweepSpec,
    first: OpSolution,
    mut observe: Option<PointObserver<'_>>,
) -> Result<SweepResult, DcError> {
    let mut points = Vec::with_capacity(spec.values.len());
    let mut total_iters = first.iterations;
    let mut refined = 0;
    let f_start = dc.lin_stats().factorizations - first.factorizations;
    points.push(record_point(
        c,
        dc,
        spec,
        spec.values[0],
        0,
        first.iterations,
        first.factorizations,
    ));
    let mut broke = notify(&mut observe, points.last());
    // The last converged points (value, unknowns, edge currents) for the
    // polynomial predictor.
    let mut hist: Vec<(f64, Vec<f64>, Vec<f64>)> = Vec::with_capacity(3);
    let mut gx = vec![0.0; dc.sys.nvar];
    let mut gi = vec![0.0; dc.sys.nedges()];
    push_history(&mut hist, spec.values[0], dc);
    for j in 1..spec.values.len() {
        if broke {
            break;
        }
        let target = spec.values[j];
        let f0 = dc.lin_stats().factorizations;
        let good = dc.state.clone();
        let from = dc.sys.param(spec.param);
        let r = if hist.len() >= 2 {
            extrapolate(&hist, target, &mut gx, &mut gi);
            dc.continue_from(spec.param, target, &gx, &gi, 12)
        } else {
            dc.continue_to(spec.param, target, 12)
        };
        let mut iters = r.iterations;
        let mut rep = r;
        // A proposal (predictor, chord steps, relaxation) stands only if
        // the state passes the acceptance test.
        if rep.converged && !accepted(dc, &rep) {
            rep.converged = false;
        }
        if !rep.converged {
            refined += 1;
            hist.clear();
            // The full strategy chain at the target from the last good point
            // (cocontent Newton converges from anywhere on monotone networks).
            dc.state = good.clone();
            dc.sys.set_param(spec.param, target);
            dc.work.mark_unfactored();
            match dc.solve() {
                Ok(s) => {
                    iters += s.iterations;
                    rep = Report {
                        converged: true,
                        residual_abs: s.residual_abs,
                        ..Report::default()
                    };
                }
                Err(_) => {
                    // Approach the target in halved steps.
                    dc.state = good.clone();
                    dc.sys.set_param(spec.param, from);
                    dc.work.mark_unfactored();
                    let (r2, it2) = approach(dc, spec.param, from, target, 0);
                    iters += it2;
                    rep = r2;
                    if !accepted(dc, &rep) {
                        let f = dc.failure(
                            &rep,
                            vec![],
                            &format!("sweep point {} did not converge", num(target)),
                        );
                        return Err(DcError::NoConvergence(Box::new(f)));
                    }
                }
            }
        }
        total_iters += iters;
        let facts = dc.lin_stats().factorizations - f0;
        log::debug!(
            "point {target}: {iters} iterations, {facts} factorizations, converged {}",
            rep.converged
        );
        points.push(record_point(c, dc, spec, target, 0, iters, facts));
        broke = notify(&mut observe, points.last());
        push_history(&mut hist, target, dc);
    }
    let factorizations = dc.lin_stats().factorizations - f_start;
    Ok(finish(SweepResult {
        points,
        folds: vec![],
        arclength: false,
        newton_iterations: total_iters,
        factorizations,
        refined_points: refined,
        first,
        max_residual: 0.0,
        max_normalized_residual: 0.0,
        jumps: vec![],
    }))
}

/// Records the converged point just evaluated by `record_point` (its
/// currents are in `dc.work.i`); keeps the last three.
fn push_history(hist: &mut Vec<(f64, Vec<f64>, Vec<f64>)>, value: f64, dc: &Dc) {
    if hist.len() == 3 {
        let mut old = hist.remove(0);
        old.0 = value;
        old.1.copy_from_slice(&dc.state.x);
        old.2.copy_from_slice(&dc.work.i);
        hist.push(old);
    } else {
        hist.push((value, dc.state.x.clone(), dc.work.i.clone()));
    }
}

/// Lagrange extrapolation of the unknowns and currents to `at` through the
/// points of `hist` (quadratic with three points: error O(h³) where the
/// solution is smooth in the parameter, against O(h²) for the tangent).
fn extrapolate(hist: &[(f64, Vec<f64>, Vec<f64>)], at: f64, x: &mut [f64], i: &mut [f64]) {
    let xs: Vec<(f64, &[f64])> = hist.iter().map(|h| (h.0, h.1.as_slice())).collect();
    crate::interp::interpolate(&xs, at, x);
    let is: Vec<(f64, &[f64])> = hist.iter().map(|h| (h.0, h.2.as_slice())).collect();
    crate::interp::interpolate(&is, at, i);
}

/// Reaches `to` from a converged point at `from` by halving the step.
fn approach(dc: &mut Dc, p: SweepParam, from: f64, to: f64, depth: usize) -> (Report, usize) {
    let mid = 0.5 * (from + to);
    let save = dc.state.clone();
    let r = dc.continue_to(p, mid, dc.tol.itl);
    let mut iters = r.iterations;
    if !r.converged {
        if depth >= 24 {
            return (r, iters);
        }
        dc.state = save;
        dc.sys.set_param(p, from);
        dc.work.mark_unfactored();
        let (r2, i2) = approach(dc, p, from, mid, depth + 1);
        iters += i2;
        if !r2.converged {
            return (r2, iters);
        }
    }
    let save = dc.state.clone();
    let r = dc.continue_to(p, to, dc.tol.itl);
    iters += r.iterations;
    if r.converged || depth >= 24 {
        return (r, iters);
    }
    dc.state = save;
    dc.sys.set_param(p, mid);
    dc.work.mark_unfactored();
    let (r2, i2) = approach(dc, p, mid, to, depth + 1);
    (r2, iters + i2)
}

/// Pseudo-arclength continuation in (x, p).
fn arclength(
    c: &Circuit,
    dc: &mut Dc,
    spec: &SweepSpec,
    first: OpSolution,
    mut observe: Option<PointObserver<'_>>,
) -> Result<SweepResult, DcError> {
    let p = spec.param;
    let vals = &spec.values;
    let p_start = vals[0];
    let p_end = *vals.last().unwrap();
    let dir = if p_end >= p_start { 1.0 } else { -1.0 };
    let span = (p_end - p_start).abs().max(1e-12);
    let grid_h = if vals.len() > 1 {
        span / (vals.len() - 1) as f64
    } else {
        span
    };
    let none = Extra::default();
    let n = dc.sys.nvar;
    let mut points = vec![record_point(
        c,
        dc,
        spec,
        p_start,
        0,
        first.iterations,
        first.factorizations,
    )];
    let mut broke = notify(&mut observe, points.last());
    let f_start = dc.lin_stats().factorizations - first.factorizations;
    let mut total_iters = first.iterations;
    let mut folds = Vec::new();
    let mut branch = 0usize;
    let mut refined = 0;
    // Everything is evaluated in the consistent (voltage-controlled) form
    // here; the mixed form is kept for the jumps across a stall.
    let cc_mixed = dc.edges.cc.clone();
    let mut jumps: Vec<(f64, f64)> = Vec::new();
    dc.edges.cc.iter_mut().for_each(|b| *b = false);
    dc.resync();

    // Tangent at the current point: J tx = −F_p, τ = (tx, 1)/‖·‖.
    let tangent = |dc: &mut Dc, prev: Option<&(Vec<f64>, f64)>| -> Option<(Vec<f64>, f64)> {
        let _ = evaluate(&dc.sys, &dc.edges, &mut dc.state, &none, &mut dc.work);
        factor(&dc.sys, &none, dc.tol.gmin.max(1e-300), &mut dc.work).ok()?;
        let mut dy = vec![0.0; dc.sys.nnodes];
        dc.sys.potentials_dparam(p, &mut dy);
        let mut fp = vec![0.0; n];
        dc.sys.residual_dparam(p, &dc.work.g, &dy, &mut fp);
        fp.iter_mut().for_each(|v| *v = -*v);
        dc.work.lin.solve(&mut fp).ok()?;
        let norm = (fp.iter().map(|v| v * v).sum::<f64>() + 1.0).sqrt();
        let mut tx: Vec<f64> = fp.iter().map(|v| v / norm).collect();
        let mut tp = 1.0 / norm;
        let sgn = match prev {
            Some((px, pp)) => {
                let dot: f64 = tx.iter().zip(px).map(|(a, b)| a * b).sum::<f64>() + tp * pp;
                if dot < 0.0 {
                    -1.0
                } else {
                    1.0
                }
            }
            None => dir,
        };
        tx.iter_mut().for_each(|v| *v *= sgn);
        tp *= sgn;
        Some((tx, tp))
    };

    let mut tau = tangent(dc, None)
        .ok_or_else(|| stuck(dc, "the Jacobian is singular at the first sweep point"))?;
    let mut ds = grid_h;
    let mut cur_p = p_start;
    let max_steps = 200 * vals.len().max(10);
    let mut steps = 0;
    while steps < max_steps {
        steps += 1;
        let x0 = dc.state.x.clone();
        let p0 = cur_p;
        // Predictor.
        let mut solved = None;
        let mut tries = 0;
        let mut stalled = false;
        while solved.is_none() {
            tries += 1;
            for k in 0..n {
                dc.state.x[k] = x0[k] + ds * tau.0[k];
            }
            let mut pp = p0 + ds * tau.1;
            dc.sys.set_param(p, pp);
            // Corrector with the arclength constraint (bordering).
            let mut ok = false;
            let mut it = 0;
            for _ in 0..15 {
                it += 1;
                let _ = evaluate(&dc.sys, &dc.edges, &mut dc.state, &none, &mut dc.work);
                let nres: f64 = dc
                    .state
                    .x
                    .iter()
                    .zip(&x0)
                    .zip(&tau.0)
                    .map(|((x, a), t)| (x - a) * t)
                    .sum::<f64>()
                    + (pp - p0) * tau.1
                    - ds;
                if factor(&dc.sys, &none, dc.tol.gmin.max(1e-300), &mut dc.work).is_err() {
                    break;
                }
                let mut a: Vec<f64> = dc.work.r.iter().map(|v| -v).collect();
                let mut dy = vec![0.0; dc.sys.nnodes];
                dc.sys.potentials_dparam(p, &mut dy);
                let mut b = vec![0.0; n];
                dc.sys.residual_dparam(p, &dc.work.g, &dy, &mut b);
                b.iter_mut().for_each(|v| *v = -*v);
                if dc.work.lin.solve(&mut a).is_err() || dc.work.lin.solve(&mut b).is_err() {
                    break;
                }
                let ta: f64 = tau.0.iter().zip(&a).map(|(t, v)| t * v).sum();
                let tb: f64 = tau.0.iter().zip(&b).map(|(t, v)| t * v).sum();
                let den = tau.1 + tb;
                if den.abs() < 1e-300 {
                    break;
                }
                let dpv = (-nres - ta) / den;
                let mut small = dpv.abs() <= dc.tol.reltol * pp.abs() + dc.tol.vntol;
                for k in 0..n {
                    let d = a[k] + b[k] * dpv;
                    if d.abs() > dc.tol.reltol * dc.state.x[k].abs() + dc.tol.vntol {
                        small = false;
                    }
                    dc.state.x[k] += d;
                }
                pp += dpv;
                dc.sys.set_param(p, pp);
                if small {
                    let _ = evaluate(&dc.sys, &dc.edges, &mut dc.state, &none, &mut dc.work);
                    let res_ok = dc
                        .work
                        .r
                        .iter()
                        .zip(dc.work.scale.iter().zip(&dc.work.floor))
                        .all(|(r, (s, f))| r.abs() <= dc.tol.abstol + dc.tol.reltol * s + f);
                    if res_ok {
                        ok = true;
                        break;
                    }
                }
            }
            total_iters += it;
            if ok {
                solved = Some((pp, it));
            } else {
                refined += 1;
                ds *= 0.5;
                dc.state.x.copy_from_slice(&x0);
                dc.sys.set_param(p, p0);
                if ds < 1e-12 * span || tries > 60 {
                    stalled = true;
                    break;
                }
            }
        }
        if stalled {
            // The corrector in voltage-controlled form stalls where power-law
            // edges (infinite slope at zero tension) all go through zero, as
            // at ζ = 0 of Algorithm 1. Cross to the next grid value with the
            // mixed (current-controlled) Newton iteration, which is finite
            // there, accept it only if it passes the acceptance test, and
            // resume the curve from it. A fold between the two values would
            // not be traced: the jump is reported.
            let next = vals
                .iter()
                .copied()
                .filter(|&g| (g - p0) * dir > 1e-12 * span)
                .min_by(|a, b| ((a - p0) * dir).total_cmp(&((b - p0) * dir)));
            let Some(g) = next else {
                return Err(stuck(
                    dc,
                    &format!("arclength continuation stalled near {p0}"),
                ));
            };
            dc.edges.cc.copy_from_slice(&cc_mixed);
            dc.state.x.copy_from_slice(&x0);
            dc.sys.set_param(p, p0);
            dc.resync();
            dc.work.mark_unfactored();
            let r = dc.continue_to(p, g, dc.tol.itl.max(20));
            let mut it = r.iterations;
            let mut ok = r.converged && dc.check_state().ok();
            if !ok {
                dc.state.x.copy_from_slice(&x0);
                dc.sys.set_param(p, g);
                dc.resync();
                dc.work.mark_unfactored();
                if let Ok(sol) = dc.solve() {
                    it += sol.iterations;
                    ok = true;
                }
            }
            total_iters += it;
            if !ok {
                dc.edges.cc.iter_mut().for_each(|b| *b = false);
                return Err(stuck(
                    dc,
                    &format!(
                        "arclength continuation stalled near {p0}, and no operating point at the next sweep value {g} was found from there"
                    ),
                ));
            }
            refined += 1;
            jumps.push((p0, g));
            points.push(record_point(c, dc, spec, g, branch, it, 0));
            broke = broke || notify(&mut observe, points.last());
            dc.edges.cc.iter_mut().for_each(|b| *b = false);
            dc.resync();
            tau = tangent(dc, Some(&tau))
                .ok_or_else(|| stuck(dc, "the Jacobian is singular on the solution curve"))?;
            cur_p = g;
            ds = grid_h;
            if (g - p_end) * dir >= 0.0 {
                break;
            }
            continue;
        }
        let (p1, it) = solved.unwrap();
        let ds_used = ds;
        let x1 = dc.state.x.clone();
        let new_tau = tangent(dc, Some(&tau))
            .ok_or_else(|| stuck(dc, "the Jacobian is singular on the solution curve"))?;
        // Step control: the curve must not turn by more than ~15° in one step
        // and the corrector must stay near its predictor, or the corrector may
        // have landed on another branch; retry with a shorter step.
        let turn: f64 = new_tau
            .0
            .iter()
            .zip(&tau.0)
            .map(|(a, b)| a * b)
            .sum::<f64>()
            + new_tau.1 * tau.1;
        let drift: f64 = (x1
            .iter()
            .zip(&x0)
            .zip(&tau.0)
            .map(|((x, a), t)| (x - a - ds_used * t).powi(2))
            .sum::<f64>()
            + (p1 - p0 - ds_used * tau.1).powi(2))
        .sqrt();
        if (turn < 0.966 || drift > 0.5 * ds_used) && ds_used > 1e-9 * span {
            refined += 1;
            ds = 0.5 * ds_used;
            dc.state.x.copy_from_slice(&x0);
            dc.sys.set_param(p, p0);
            dc.resync();
            continue;
        }
        // Fold: the p-component of the tangent changes sign.
        if new_tau.1 * tau.1 < 0.0 {
            let fold = locate_fold(c, dc, spec, ds_used, (&x0, p0, tau.1), (&x1, p1, new_tau.1));
            folds.push(fold);
            branch += 1;
            dc.state.x.copy_from_slice(&x1);
            dc.sys.set_param(p, p1);
            let _ = evaluate(&dc.sys, &dc.edges, &mut dc.state, &none, &mut dc.work);
        }
        // Sample grid values crossed between p0 and p1 (in the direction of travel).
        let going_up = p1 > p0;
        let (lo, hi) = if going_up { (p0, p1) } else { (p1, p0) };
        let mut crossed: Vec<f64> = vals
            .iter()
            .copied()
            .filter(|&g| {
                if going_up {
                    g > lo && g <= hi
                } else {
                    g >= lo && g < hi
                }
            })
            .collect();
        // In the direction of travel, whatever the order of `vals`.
        crossed.sort_by(|a, b| {
            if going_up {
                a.total_cmp(b)
            } else {
                b.total_cmp(a)
            }
        });
        for g in crossed {
            if points
                .last()
                .is_some_and(|q: &SweepPoint| q.value == g && q.branch == branch)
            {
                continue;
            }
            let s = (g - p0) / (p1 - p0);
            dc.state
                .x
                .iter_mut()
                .zip(x0.iter().zip(&x1))
                .for_each(|(x, (a, b))| *x = a + s * (b - a));
            dc.sys.set_param(p, g);
            dc.resync();
            let opts = HybridOpts {
                max_iter: dc.tol.itl.max(1),
                reuse: false,
                min_iter: 1,
                current_test: true,
            };
            let r = hybrid(
                &dc.sys,
                &dc.edges,
                &mut dc.state,
                &none,
                &dc.tol,
                opts,
                &mut dc.work,
            );
            total_iters += r.iterations;
            if !accepted(dc, &r) {
                dc.edges.cc.iter_mut().for_each(|b| *b = false);
                return Err(stuck(
                    dc,
                    &format!(
                        "the sweep value {g} on branch {branch} of the solution curve did not converge to an accepted operating point"
                    ),
                ));
            }
            points.push(record_point(
                c,
                dc,
                spec,
                g,
                branch,
                r.iterations,
                r.factorizations,
            ));
            broke = broke || notify(&mut observe, points.last());
        }
        if broke {
            break;
        }
        dc.state.x.copy_from_slice(&x1);
        dc.sys.set_param(p, p1);
        dc.resync();
        tau = new_tau;
        cur_p = p1;
        if it <= 4 {
            ds = (ds * 1.5).min(2.0 * grid_h);
        }
        // Done when past the end of the range in the sweep direction.
        if (p1 - p_end) * dir >= 0.0 {
            break;
        }
        // Left the range backwards on a branch that never returns.
        if (p_start - p1) * dir > span {
            return Err(stuck(
                dc,
                &format!(
                    "the solution curve turned back at {} and left the range [{p_start}, {p_end}] without reaching {p_end}",
                    folds.last().map(|f: &Fold| f.value).unwrap_or(p1)
                ),
            ));
        }
    }
    if !broke && (cur_p - p_end) * dir < 0.0 {
        return Err(stuck(
            dc,
            &format!("arclength continuation stopped at {cur_p} after {steps} steps without reaching {p_end}"),
        ));
    }
    let factorizations = dc.lin_stats().factorizations - f_start;
    Ok(finish(SweepResult {
        points,
        folds,
        arclength: true,
        newton_iterations: total_iters,
        factorizations,
        refined_points: refined,
        first,
        max_residual: 0.0,
        max_normalized_residual: 0.0,
        jumps,
    }))
}

/// Locates the turning point inside a step of arclength `len` whose end
/// tangents point opposite ways in p: dp/ds is interpolated linearly along
/// the step, and p(s) integrated to its extremum (accurate to O(len²)).
fn locate_fold(
    c: &Circuit,
    dc: &mut Dc,
    spec: &SweepSpec,
    len: f64,
    a: (&[f64], f64, f64),
    b: (&[f64], f64, f64),
) -> Fold {
    let (xa, pa, ta) = a;
    let (xb, _pb, tb) = b;
    let sigma = (len * ta / (ta - tb)).clamp(0.0, len);
    let pfold = pa + ta * sigma + (tb - ta) * sigma * sigma / (2.0 * len.max(1e-300));
    let frac = if len > 0.0 { sigma / len } else { 0.5 };
    let mut x: Vec<f64> = xa.iter().zip(xb).map(|(u, v)| u + frac * (v - u)).collect();
    std::mem::swap(&mut dc.state.x, &mut x);
    dc.sys.set_param(spec.param, pfold);
    let none = Extra::default();
    let _ = evaluate(&dc.sys, &dc.edges, &mut dc.state, &none, &mut dc.work);
    let (i, y) = (dc.work.i.clone(), dc.work.y.clone());
    let resp = response(dc, spec.param, &i, &y, c);
    std::mem::swap(&mut dc.state.x, &mut x);
    Fold {
        value: pfold,
        response: resp,
    }
}

fn stuck(dc: &mut Dc, msg: &str) -> DcError {
    let r = Report {
        residual_abs: dc.work.r.iter().fold(0.0, |a, b| a.max(b.abs())),
        ..Report::default()
    };
    DcError::NoConvergence(Box::new(dc.failure(&r, vec![], msg)))
}

/// Rounds `v` to a few digits below the grid spacing `h`, so that
/// `0 + 94·0.01` prints as 0.94 (the grid's intent) rather than
/// 0.9400000000000001.
fn tidy(v: f64, h: f64) -> f64 {
    if !(h > 0.0) || !v.is_finite() {
        return v;
    }
    let digits = (3.0 - h.log10().floor()).clamp(0.0, 15.0) as usize;
    let r: f64 = format!("{v:.digits$}").parse().unwrap_or(v);
    if (r - v).abs() <= 1e-9 * h {
        r
    } else {
        v
    }
}

/// Sample points for a sweep: `points` evenly spaced values from start to
/// stop, or values `start + k·step` up to stop.
pub fn grid(
    start: f64,
    stop: f64,
    points: Option<usize>,
    step: Option<f64>,
) -> Result<Vec<f64>, String> {
    if !start.is_finite() || !stop.is_finite() {
        return Err("the sweep bounds must be finite numbers".into());
    }
    if let Some(h) = step {
        if !(h > 0.0) || !h.is_finite() {
            return Err(format!("--step {} must be a positive number", num(h)));
        }
        // Count the points in f64 first: `span / h` can be 1e308 or infinite
        // (the span of -1e308..1e308 overflows), and `as usize` saturates, so
        // the limit must be checked before anything is converted or allocated.
        let span = (stop - start).abs();
        let count = span / h + 1e-9;
        if !count.is_finite() || count.floor() + 1.0 > MAX_POINTS as f64 {
            return Err(format!(
                "the sweep from {} to {} with --step {} would have {} points (limit 10^7); use a larger step",
                num(start),
                num(stop),
                num(h),
                if count.is_finite() { format!("{:.3e}", count.floor() + 1.0) } else { "infinitely many".into() }
            ));
        }
        let n = count.floor() as usize + 1;
        // A step below the spacing of f64 at the bounds would repeat values.
        let big = start.abs().max(stop.abs());
        if n > 1 && big + h == big {
            return Err(format!(
                "--step {} is below the resolution of a double at {}; use a larger step",
                num(h),
                num(big)
            ));
        }
        let s = if stop >= start { h } else { -h };
        let mut v: Vec<f64> = (0..n).map(|k| tidy(start + k as f64 * s, h)).collect();
        if (v[n - 1] - stop).abs() > 1e-9 * h {
            v.push(stop);
        } else {
            v[n - 1] = stop;
        }
        return Ok(v);
    }
    let n = points.unwrap_or(201);
    if n == 0 {
        return Err("--points must be at least 1".into());
    }
    if n > MAX_POINTS {
        return Err("--points is limited to 10^7".into());
    }
    if n == 1 {
        return Ok(vec![start]);
    }
    // start·(1 − t) + stop·t stays finite when stop − start overflows.
    let m = (n - 1) as f64;
    let lerp = |k: f64| {
        if (stop - start).is_finite() {
            start + (stop - start) * k / m
        } else {
            start * (1.0 - k / m) + stop * (k / m)
        }
    };
    let h = (stop / 2.0 - start / 2.0).abs() * 2.0 / (n - 1) as f64;
    let mut v: Vec<f64> = (0..n).map(|k| tidy(lerp(k as f64), h)).collect();
    v[0] = start;
    v[n - 1] = stop;
    Ok(v)
}

/// The most sample points a sweep may have.
const MAX_POINTS: usize = 10_000_000;

/// Chooses a strategy label for points of a sweep.
pub fn strategy_label(r: &SweepResult) -> Strategy {
    if r.refined_points > 0 {
        Strategy::Continuation
    } else {
        r.first.strategy
    }
}

#[cfg(test)]
mod grid_tests {
    use super::grid;

    /// Steps so small that the point count overflows usize (or is infinite)
    /// used to wrap in `as usize` and index out of bounds; they must be
    /// refused by the 10^7 limit with a short message.
    #[test]
    fn tiny_steps_and_huge_spans_are_refused() {
        for (a, b, h) in [
            (-1.0, 1.0, 1e-300),
            (-1.0, 1.0, 1e-19),
            (-1.0, 1.0, 5e-324),
            (-1e308, 1e308, 1.0),
            (0.0, 1.0, 1e-7),
        ] {
            let e = grid(a, b, None, Some(h)).expect_err("over the limit");
            assert!(e.contains("limit 10^7"), "{e}");
            assert!(e.len() < 200, "message not bounded: {e}");
        }
    }

    /// A step below the f64 spacing at the bounds would repeat values.
    #[test]
    fn step_below_resolution_is_refused() {
        let e = grid(1e20, 1e20 + 1e5, None, Some(1.0)).expect_err("below ulp");
        assert!(e.contains("resolution"), "{e}");
    }

    /// Evenly spaced points across a span that overflows f64 stay finite,
    /// ordered and end exactly at the bounds.
    #[test]
    fn points_across_an_overflowing_span_are_finite() {
        let v = grid(-1e308, 1e308, Some(5), None).unwrap();
        assert_eq!(v.len(), 5);
        assert_eq!((v[0], v[4]), (-1e308, 1e308));
        assert!(v.iter().all(|x| x.is_finite()), "{v:?}");
        assert!(v.windows(2).all(|w| w[0] < w[1]), "{v:?}");
        assert_eq!(v[2], 0.0);
    }

    /// The limit itself: exactly 10^7 points is allowed (0..=9 999 999).
    #[test]
    fn the_limit_is_inclusive() {
        assert_eq!(
            grid(0.0, 9_999_999.0, None, Some(1.0)).unwrap().len(),
            10_000_000
        );
        assert!(grid(0.0, 10_000_000.0, None, Some(1.0)).is_err());
    }
}
