//! DC sweeps: the paper's Algorithm 1 (a voltage source ζ between two
//! terminals, the flow μ̄(ζ) into the two-terminal network at each sample)
//! and `.dc` sweeps of an existing source.
//!
//! Networks of monotone edges have a unique operating point for every ζ
//! (paper: the existence proposition), so the sweep is natural-parameter
//! continuation (`natural` here): a predictor from the last points, then
//! hybrid Newton reusing the factorisation while it contracts; a point that
//! fails gets the full strategy chain, then is approached in halved steps.
//! When some edge is not monotone the terminal relation may fold (several μ
//! for one ζ): the sweep then follows the solution curve by pseudo-arclength
//! continuation (`arclength`), reports the folds, and samples the curve
//! where it crosses the requested ζ values on every branch. The steps both
//! are made of are [`crate::op::continuation`]'s.
//!
//! Also here: the sample values ([`grid`]), the circuit of Algorithm 1
//! ([`two_terminal`]) and the `.model pwl` card of a sweep
//! ([`SweepResult::pwl_model`]).

mod arclength;
mod grid;
mod pwl;

pub use grid::{grid, point_count, GridError, MAX_POINTS};
pub use pwl::{PwlError, PwlModel};

use crate::interp::interpolate;
use crate::linsys::BackendChoice;
use crate::newton::Report;
use crate::op::{Dc, DcError, Failure, OpSolution, Strategy};
use crate::system::SweepParam;
use sncircuit_model::family::num;
use sncircuit_model::{Circuit, Source};

/// What to sweep.
#[derive(Debug, Clone)]
pub struct SweepSpec {
    /// The source whose value is swept.
    pub param: SweepParam,
    /// The values, in sweep order.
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
    /// Newton iterations spent on this point.
    pub iterations: usize,
    /// Factorisations spent on this point.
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
    /// The swept value at the turning point.
    pub value: f64,
    /// The response there.
    pub response: f64,
}

/// A finished sweep.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SweepResult {
    /// The samples, in the order computed (along the solution curve).
    pub points: Vec<SweepPoint>,
    /// The turning points passed.
    pub folds: Vec<Fold>,
    /// Whether arclength continuation was used.
    pub arclength: bool,
    /// Newton iterations over the whole sweep (the first point's included).
    pub newton_iterations: usize,
    /// Factorisations over the whole sweep.
    pub factorizations: usize,
    /// Points that needed step refinement or a full operating-point solve.
    pub refined_points: usize,
    /// The operating point at the first value.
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
    /// Factorisations per output point.
    pub fn factorizations_per_point(&self) -> f64 {
        self.factorizations as f64 / self.points.len().max(1) as f64
    }
    /// Newton iterations per output point.
    pub fn iterations_per_point(&self) -> f64 {
        self.newton_iterations as f64 / self.points.len().max(1) as f64
    }
}

/// Why [`two_terminal`] cannot build the circuit of Algorithm 1. Names are
/// reported as given; a front end may add suggestions from the circuit's
/// node names.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TerminalError {
    /// An edge to remove is not in the circuit (the message of
    /// [`Circuit::without_edges`]).
    #[error("{0}")]
    NoEdge(String),
    /// A terminal is not a node of the circuit.
    #[error("no node named `{0}`")]
    NoNode(String),
    /// Both terminals are the same node.
    #[error("the terminals `{0}` and `{1}` are the same node")]
    SameNode(String, String),
}

/// The circuit for Algorithm 1: `c` without `without`, plus an ideal voltage
/// source `vsweep` from `p` (+) to `q` (−). Returns the circuit and the index
/// of the new source.
pub fn two_terminal(
    c: &Circuit,
    p: &str,
    q: &str,
    without: &[String],
) -> Result<(Circuit, usize), TerminalError> {
    let mut c = c.without_edges(without).map_err(TerminalError::NoEdge)?;
    let tp = c.term(p).ok_or_else(|| TerminalError::NoNode(p.into()))?;
    let tq = c.term(q).ok_or_else(|| TerminalError::NoNode(q.into()))?;
    if tp == tq {
        return Err(TerminalError::SameNode(p.into(), q.into()));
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
        return Err(DcError::NoConvergence(Box::new(Failure {
            message: "the sweep has no points".into(),
            residual_abs: 0.0,
            worst_nodes: vec![],
            worst_edges: vec![],
            attempts: vec![],
        })));
    }
    dc.set_param(spec.param, spec.values[0]);
    let first = dc.solve()?;
    if dc.all_monotone() {
        natural(&mut dc, spec, first, observe)
    } else {
        arclength::arclength(&mut dc, spec, first, observe)
    }
}

/// The output point at the current state (evaluated by the acceptance test).
fn record_point(
    dc: &mut Dc,
    spec: &SweepSpec,
    value: f64,
    branch: usize,
    iters: usize,
    facts: usize,
) -> SweepPoint {
    let k = dc.check_state();
    let y = dc.potentials();
    SweepPoint {
        value,
        response: dc.response(spec.param),
        recorded: spec.record.iter().map(|&n| y[n]).collect(),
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

/// The error of a continuation that stopped, at the current state.
fn stuck(dc: &mut Dc, msg: &str) -> DcError {
    DcError::NoConvergence(Box::new(dc.failure_here(msg)))
}

/// The result's summary residuals from its points.
fn finish(mut r: SweepResult) -> SweepResult {
    r.max_residual = r.points.iter().map(|p| p.residual_abs).fold(0.0, f64::max);
    r.max_normalized_residual = r.points.iter().map(|p| p.kcl).fold(0.0, f64::max);
    r
}

/// Natural-parameter continuation through the values, in order.
fn natural(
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
        dc,
        spec,
        spec.values[0],
        0,
        first.iterations,
        first.factorizations,
    ));
    let mut broke = notify(&mut observe, points.last());
    let mut hist = History::new(dc);
    hist.push(spec.values[0], dc);
    for j in 1..spec.values.len() {
        if broke {
            break;
        }
        let target = spec.values[j];
        let f0 = dc.lin_stats().factorizations;
        let good = dc.snapshot();
        let from = dc.param(spec.param);
        let r = match hist.extrapolate(target) {
            Some((gx, gi)) => dc.continue_from(spec.param, target, gx, gi, 12),
            None => dc.continue_to(spec.param, target, 12),
        };
        let mut iters = r.iterations;
        let mut converged = r.converged;
        // A proposal (predictor, chord steps, relaxation) stands only if
        // the state passes the acceptance test.
        if converged && !accepted(dc, &r) {
            converged = false;
        }
        if !converged {
            refined += 1;
            hist.clear();
            iters += recover(dc, spec.param, &good, from, target)?;
            converged = true;
        }
        total_iters += iters;
        let facts = dc.lin_stats().factorizations - f0;
        log::debug!(
            "point {target}: {iters} iterations, {facts} factorizations, converged {converged}"
        );
        points.push(record_point(dc, spec, target, 0, iters, facts));
        broke = notify(&mut observe, points.last());
        hist.push(target, dc);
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

/// A point the continuation step missed: the full strategy chain at the
/// target from the last good point (cocontent Newton converges from
/// anywhere on monotone networks), else the target approached in halved
/// steps from `from`. Returns the iterations spent.
fn recover(
    dc: &mut Dc,
    p: SweepParam,
    good: &crate::newton::State,
    from: f64,
    target: f64,
) -> Result<usize, DcError> {
    dc.restore(good, p, target);
    if let Ok(s) = dc.solve() {
        return Ok(s.iterations);
    }
    dc.restore(good, p, from);
    let (r, iters) = approach(dc, p, from, target, 0);
    if !accepted(dc, &r) {
        let f = dc.failure(
            &r,
            vec![],
            &format!("sweep point {} did not converge", num(target)),
        );
        return Err(DcError::NoConvergence(Box::new(f)));
    }
    Ok(iters)
}

/// The last three converged points (value, unknowns, edge currents) of a
/// natural sweep, for the polynomial predictor.
struct History {
    points: Vec<(f64, Vec<f64>, Vec<f64>)>,
    /// The extrapolated unknowns and currents.
    x: Vec<f64>,
    i: Vec<f64>,
}

impl History {
    fn new(dc: &Dc) -> History {
        History {
            points: Vec::with_capacity(3),
            x: vec![0.0; dc.unknown_count()],
            i: vec![0.0; dc.edge_count()],
        }
    }

    fn clear(&mut self) {
        self.points.clear();
    }

    /// Records the converged point just evaluated by `record_point` (its
    /// currents are the last evaluation's); keeps the last three.
    fn push(&mut self, value: f64, dc: &Dc) {
        if self.points.len() == 3 {
            self.points.rotate_left(1);
            let last = &mut self.points[2];
            last.0 = value;
            last.1.copy_from_slice(dc.unknowns());
            last.2.copy_from_slice(dc.flows());
        } else {
            self.points
                .push((value, dc.unknowns().to_vec(), dc.flows().to_vec()));
        }
    }

    /// Lagrange extrapolation of the unknowns and currents to `at` through
    /// the points kept (quadratic with three points: error O(h³) where the
    /// solution is smooth in the parameter, against O(h²) for the tangent);
    /// `None` with fewer than two.
    fn extrapolate(&mut self, at: f64) -> Option<(&[f64], &[f64])> {
        if self.points.len() < 2 {
            return None;
        }
        let xs: Vec<(f64, &[f64])> = self.points.iter().map(|h| (h.0, h.1.as_slice())).collect();
        interpolate(&xs, at, &mut self.x);
        let is: Vec<(f64, &[f64])> = self.points.iter().map(|h| (h.0, h.2.as_slice())).collect();
        interpolate(&is, at, &mut self.i);
        Some((&self.x, &self.i))
    }
}

/// Reaches `to` from a converged point at `from` by halving the step.
fn approach(dc: &mut Dc, p: SweepParam, from: f64, to: f64, depth: usize) -> (Report, usize) {
    let itl = dc.tol().itl;
    let mid = 0.5 * (from + to);
    let save = dc.snapshot();
    let r = dc.continue_to(p, mid, itl);
    let mut iters = r.iterations;
    if !r.converged {
        if depth >= 24 {
            return (r, iters);
        }
        dc.restore(&save, p, from);
        let (r2, i2) = approach(dc, p, from, mid, depth + 1);
        iters += i2;
        if !r2.converged {
            return (r2, iters);
        }
    }
    let save = dc.snapshot();
    let r = dc.continue_to(p, to, itl);
    iters += r.iterations;
    if r.converged || depth >= 24 {
        return (r, iters);
    }
    dc.restore(&save, p, mid);
    let (r2, i2) = approach(dc, p, mid, to, depth + 1);
    (r2, iters + i2)
}

/// Chooses a strategy label for points of a sweep.
pub fn strategy_label(r: &SweepResult) -> Strategy {
    if r.refined_points > 0 {
        Strategy::Continuation
    } else {
        r.first.strategy
    }
}
