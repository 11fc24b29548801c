//! Transient simulation of the RC network C·ẏ = −E·ψ(Eᵀy) + sources.
//!
//! Variable-step BDF2 (SPICE's Gear-2) started with backward Euler. Each step
//! solves the discretised nodal equations with the hybrid Newton iteration
//! (power-law edges in current-controlled form), reusing the symbolic
//! factorisation. The local truncation error is estimated by the Milne
//! device — the difference between the polynomial predictor and the
//! corrector, scaled by the ratio of their error constants for the actual
//! step sizes — and held below `trtol·(reltol·|y| + vntol)` per node. Outputs
//! on the requested grid are interpolated with the step's quadratic.
//!
//! Because every edge current leaves one node and enters another, 1ᵀ·KCL = 0
//! and BDF conserves Σ C_i y_i exactly (the predictor is a combination of
//! past states with weights summing to one, and each Newton step solves the
//! linear part exactly), so the charge drift is at rounding level: a free,
//! sharp check on the integrator.

use crate::linsys::{BackendChoice, LinError, LinSolver};
use crate::newton::{cocontent_newton, hybrid, Edges, Extra, HybridOpts, State, Tol, Work};
use crate::system::{System, SystemError};
use sncircuit_model::waveform::Resolved;
use sncircuit_model::{Circuit, SourceKind};

/// A capacitor between two nodes, discretised: over a step with BDF
/// coefficients (a1, a2, β) its current C·v̇ is C/(hβ)·(v − a1·vₙ − a2·vₙ₋₁),
/// a conductance G = C/(hβ) in parallel with a history term. As an edge
/// ψ(v) = G·(v − v₀) it stamps exactly the capacitance matrix's C/(hβ)
/// entries into the Newton matrix (the grounded capacitances stay on its
/// diagonal, the fast path).
#[derive(Debug)]
struct Companion {
    g: f64,
    v0: f64,
    traits: sncircuit_model::EdgeTraits,
}

impl Companion {
    fn new(g: f64, v0: f64) -> Companion {
        use sncircuit_model::EdgeFunction;
        let traits = sncircuit_model::family::linear::Linear::new(g)
            .traits()
            .clone();
        Companion { g, v0, traits }
    }
}

impl sncircuit_model::EdgeFunction for Companion {
    fn family(&self) -> sncircuit_model::Family {
        sncircuit_model::Family::Linear
    }
    fn eval(&self, v: f64) -> f64 {
        self.g * (v - self.v0)
    }
    fn eval_slope(&self, v: f64) -> (f64, f64) {
        (self.g * (v - self.v0), self.g)
    }
    fn cocontent(&self, v: f64) -> f64 {
        self.g * (0.5 * v * v - self.v0 * v)
    }
    fn traits(&self) -> &sncircuit_model::EdgeTraits {
        &self.traits
    }
    fn inverse(&self, i: f64) -> Option<f64> {
        (self.g > 0.0).then(|| self.v0 + i / self.g)
    }
    fn ngspice(&self, v: &str) -> String {
        format!("{}*({v}-{})", self.g, self.v0)
    }
    fn describe(&self) -> String {
        format!("capacitor companion(g={}, v0={})", self.g, self.v0)
    }
    fn params(&self) -> Vec<(&'static str, f64)> {
        vec![("g", self.g), ("v0", self.v0)]
    }
}

/// The circuit with one edge per floating capacitor appended (placeholders
/// until the first step sets their companions).
fn with_companions(c: &Circuit, tstep: f64) -> Circuit {
    let mut t = c.clone();
    for k in &c.floating_caps {
        t.edges.push(sncircuit_model::Edge {
            name: k.name.clone(),
            a: sncircuit_model::Term::Node(k.a),
            b: sncircuit_model::Term::Node(k.b),
            func: std::sync::Arc::new(Companion::new(k.capacitance / tstep, 0.0)),
            origin: sncircuit_model::EdgeOrigin::Resistor,
            span: k.span,
        });
    }
    t
}

/// The time-dependent sources of a transient, with SPICE's defaults filled
/// in from `tstep`/`tstop`.
struct Sources {
    waves: Vec<(SourceKind, usize, Resolved)>,
    /// Some voltage source varies: group offsets move with time.
    voltage: bool,
    node_cap: Vec<f64>,
}

impl Sources {
    fn new(c: &Circuit, spec: &TranSpec) -> Sources {
        let waves: Vec<(SourceKind, usize, Resolved)> = c
            .waves
            .iter()
            .map(|w| (w.kind, w.index, w.wave.resolve(spec.tstep, spec.tstop)))
            .collect();
        Sources {
            voltage: waves.iter().any(|w| w.0 == SourceKind::Voltage),
            waves,
            node_cap: c.nodes.iter().map(|n| n.capacitance).collect(),
        }
    }

    fn timed(&self) -> bool {
        !self.waves.is_empty()
    }

    /// Sets the system's source values to the waveforms at `t`.
    fn set(&self, sys: &mut System, t: f64) {
        for (kind, i, w) in &self.waves {
            let v = w.value(t);
            match kind {
                SourceKind::Voltage => sys.vsrc[*i] = v,
                SourceKind::Current => sys.isrc[*i] = v,
            }
        }
    }

    /// The first waveform corner after `t + eps` (a breakpoint).
    fn next_break(&self, t: f64, eps: f64) -> Option<f64> {
        self.waves
            .iter()
            .filter_map(|w| w.2.next_break(t, eps))
            .min_by(f64::total_cmp)
    }

    /// The offset charge of every group at time `t` (sources left at `t`).
    fn offset_charge(&self, sys: &mut System, t: f64, out: &mut [f64]) {
        self.set(sys, t);
        sys.offset_charge(&self.node_cap, out);
    }
}

/// What to simulate.
#[derive(Debug, Clone)]
pub struct TranSpec {
    pub tstart: f64,
    pub tstop: f64,
    /// Output interval.
    pub tstep: f64,
    /// Largest internal step (default: the smaller of tstep and (tstop − tstart)/50, as SPICE).
    pub tmax: Option<f64>,
    /// Initial potential of every node.
    pub initial: Vec<f64>,
    /// Nodes to record.
    pub record: Vec<usize>,
    /// Record every accepted step instead of the output grid.
    pub every_step: bool,
    /// Stop when ‖ẏ‖∞ stays below this for the last steps.
    pub steady: Option<f64>,
}

/// How the run ended.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum Stop {
    Completed,
    /// ‖ẏ‖∞ fell below the steady-state tolerance at this time.
    SteadyState {
        time: f64,
    },
    /// A potential exceeded the divergence bound.
    Diverged {
        time: f64,
        nodes: Vec<usize>,
    },
    /// The observer of [`transient_observed`] asked to stop (Ctrl-C).
    Interrupted {
        time: f64,
    },
}

/// One output sample, as passed to the observer of [`transient_observed`].
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a> {
    pub time: f64,
    /// The recorded potentials (`TranSpec::record`, in that order).
    pub row: &'a [f64],
    pub tstart: f64,
    pub tstop: f64,
}

/// The observer of [`transient_observed`]: called at every output sample;
/// `Break` stops the run (`Stop::Interrupted`).
pub type Observer<'o> = &'o mut dyn FnMut(Sample<'_>) -> std::ops::ControlFlow<()>;

/// Where output samples go: kept in the result, or handed to an observer
/// (which then owns them: nothing is kept, so memory does not grow with the
/// number of points).
struct Sink<'s, 'o> {
    times: Vec<f64>,
    rows: Vec<Vec<f64>>,
    observe: Option<Observer<'o>>,
    record: &'s [usize],
    last: Option<f64>,
    broke: bool,
    tstart: f64,
    tstop: f64,
}

impl Sink<'_, '_> {
    fn push(&mut self, t: f64, y: &[f64]) {
        let row: Vec<f64> = self.record.iter().map(|&k| y[k]).collect();
        self.last = Some(t);
        match self.observe.as_mut() {
            Some(f) => {
                let s = Sample {
                    time: t,
                    row: &row,
                    tstart: self.tstart,
                    tstop: self.tstop,
                };
                if f(s).is_break() {
                    self.broke = true;
                }
            }
            None => {
                self.times.push(t);
                self.rows.push(row);
            }
        }
    }
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct TranStats {
    pub accepted: usize,
    pub rejected: usize,
    pub newton_iterations: usize,
    pub factorizations: usize,
    pub smallest_step: f64,
    pub largest_step: f64,
}

#[derive(Debug, Clone)]
pub struct TranResult {
    pub times: Vec<f64>,
    /// Recorded potentials, one row per time.
    pub rows: Vec<Vec<f64>>,
    pub final_time: f64,
    pub final_potentials: Vec<f64>,
    /// max |ẏ| at the end (difference quotient over the last accepted steps).
    pub final_rate: f64,
    pub stop: Stop,
    pub stats: TranStats,
    pub charge_initial: f64,
    pub charge_final: f64,
}

impl TranResult {
    /// |Σ C y(end) − Σ C y(0)| relative to Σ C |y(0)|.
    pub fn charge_drift(&self, c: &Circuit) -> f64 {
        let scale: f64 = c
            .nodes
            .iter()
            .zip(&self.final_potentials)
            .map(|(n, _)| n.capacitance)
            .sum::<f64>()
            * self
                .final_potentials
                .iter()
                .fold(0.0f64, |a, b| a.max(b.abs()))
                .max(1e-300);
        (self.charge_final - self.charge_initial).abs() / scale
    }
}

#[derive(Debug, Clone, thiserror::Error)]
pub enum TranError {
    #[error("{0}")]
    System(#[from] SystemError),
    #[error("{0}")]
    Linear(#[from] LinError),
    /// The step fell below the minimum step (`.options delmin`).
    #[error("timestep too small at t = {time:.6e} (h = {step:.3e}): the Newton iteration does not converge there{detail}")]
    StepTooSmall {
        time: f64,
        step: f64,
        detail: String,
        /// The output rows computed before the failure.
        partial: Box<Partial>,
    },
    /// The run used, or at its recent rate would need, more than
    /// `.options maxsteps` time steps.
    #[error("{reason} at t = {time:.6e} (h = {step:.3e}; {steps} steps attempted, limit maxsteps = {limit}){detail}")]
    StepLimit {
        time: f64,
        step: f64,
        steps: u64,
        limit: u64,
        reason: String,
        detail: String,
        /// The output rows computed before the stop.
        partial: Box<Partial>,
    },
    #[error("the transient needs at least one node")]
    Empty,
}

/// Output rows computed before a transient failed (the times and recorded
/// potentials, as in [`TranResult`]).
#[derive(Debug, Clone, Default)]
pub struct Partial {
    pub times: Vec<f64>,
    pub rows: Vec<Vec<f64>>,
}

/// The steps a transient may take when `.options maxsteps` is not given:
/// max(10⁶, 10·tstop/tmax) (a run at the largest step needs tstop/tmax).
pub fn default_max_steps(tstop: f64, tmax: f64) -> u64 {
    let need = 10.0 * tstop / tmax;
    if need.is_finite() {
        need.clamp(1e6, 1e15) as u64
    } else {
        1_000_000_000_000_000
    }
}

/// Names what stopped the Newton iteration of a rejected step: an edge
/// whose current is not finite, else the edge with the largest
/// current/tension mismatch, and the node with the largest KCL residual
/// with the steepest edge there (largest |dψ/dv|).
fn blame(c: &Circuit, sys: &System, r: &crate::newton::Report, w: &Work) -> String {
    if let Some((k, v)) = r.nonfinite_edge {
        return format!(
            "; edge `{}` is not finite at tension {v:.6e} V",
            c.edges[k].name
        );
    }
    let mut s = String::new();
    if let Some(k) = r.worst_edge {
        s += &format!("; worst edge `{}`", c.edges[k].name);
    }
    if let Some(v) = r.worst_var {
        if let Some(n) = (0..sys.nnodes).find(|&n| sys.node_var[n] == Some(v as u32)) {
            s += &format!("; worst node `{}`", c.nodes[n].name);
        }
        let at_v = |k: &usize| {
            let (a, b) = sys.edge_vars(*k);
            a == Some(v) || b == Some(v)
        };
        let steepest = (0..sys.nedges().min(w.g.len()))
            .filter(at_v)
            .max_by(|&a, &b| w.g[a].abs().total_cmp(&w.g[b].abs()));
        if let (Some(k), None) = (steepest, r.worst_edge) {
            s += &format!(
                " (steepest edge there: `{}`, slope {:.3e} S)",
                c.edges[k].name, w.g[k]
            );
        }
    }
    s + &format!("; KCL residual {:.2e} A", r.residual_abs)
}

/// Runs a transient.
pub fn transient(
    c: &Circuit,
    spec: &TranSpec,
    backend: BackendChoice,
) -> Result<TranResult, TranError> {
    transient_observed(c, spec, backend, None)
}

/// Runs a transient, handing each output sample to `observe` (when given)
/// instead of keeping it: `TranResult::times`/`rows` then stay empty. Used
/// to stream rows to a file, draw progress, and stop on Ctrl-C.
pub fn transient_observed(
    c: &Circuit,
    spec: &TranSpec,
    backend: BackendChoice,
    observe: Option<Observer<'_>>,
) -> Result<TranResult, TranError> {
    let with_caps;
    let first_cap = c.edges.len();
    let caps: Vec<(usize, usize, f64)> = c
        .floating_caps
        .iter()
        .map(|k| (k.a, k.b, k.capacitance))
        .collect();
    let c: &Circuit = if caps.is_empty() {
        c
    } else {
        with_caps = with_companions(c, spec.tstep);
        &with_caps
    };
    let mut sys = System::new_transient(c)?;
    // Time-dependent sources: values at t = 0 (SPICE starts a transient
    // from the waveforms' initial values, not their DC values).
    let sources = Sources::new(c, spec);
    sources.set(&mut sys, 0.0);
    let o = &c.options;
    let tol = Tol {
        reltol: o.reltol,
        abstol: o.abstol,
        vntol: o.vntol,
        gmin: 0.0,
        itl: o.itl4.max(1),
    };
    let mut edges = Edges::new(c, &tol);
    let mut yhist = vec![0.0; if caps.is_empty() { 0 } else { nn_of(c) }];
    let mut yhist2 = yhist.clone();
    let lin = LinSolver::new(sys.pattern.clone(), backend)?;
    let mut w = Work::new(&sys, lin);
    let n = sys.nvar;
    let nn = sys.nnodes;
    let mut st = State {
        x: sys.unknowns_from(&spec.initial),
        vhat: vec![0.0; sys.nedges()],
    };
    let span = spec.tstop;
    // SPICE's default: the smaller of tstep and (tstop − tstart)/50.
    let tmax = spec
        .tmax
        .unwrap_or_else(|| spec.tstep.min((spec.tstop - spec.tstart) / 50.0))
        .min(span)
        .max(1e-300);
    // SPICE's minimum step, delmin = 1e-11·tmax (ngspice), kept above the
    // resolution of t near tstop (a step below it would not advance t).
    let hmin = if o.delmin > 0.0 {
        o.delmin
    } else {
        1e-11 * tmax
    }
    .max(8.0 * f64::EPSILON * span.max(1e-300));
    let max_steps = if o.maxsteps > 0 {
        o.maxsteps
    } else {
        default_max_steps(span, tmax)
    };
    // t at every 1000th attempted step, for the rate test below.
    let mut checkpoints: Vec<f64> = vec![0.0];
    // What made the last step be rejected (reported with a step limit).
    let mut cause = String::new();
    let cap: Vec<f64> = sys.cap.clone();
    let opts = HybridOpts {
        max_iter: tol.itl.max(4),
        reuse: false,
        min_iter: 1,
        current_test: false,
    };

    let mut y = vec![0.0; nn];
    sys.potentials(&st.x, &mut y);
    {
        let mut v = vec![0.0; sys.nedges()];
        sys.tensions(&y, &mut v);
        st.vhat.copy_from_slice(&v);
    }
    let charge = |y: &[f64]| -> f64 {
        c.nodes
            .iter()
            .zip(y)
            .map(|(nd, v)| nd.capacitance * v)
            .sum()
    };
    let charge_initial = charge(&y);

    // History: (t, x) of the last three accepted points.
    let mut hist: Vec<(f64, Vec<f64>)> = vec![(0.0, st.x.clone())];
    let mut sink = Sink {
        times: Vec::new(),
        rows: Vec::new(),
        observe,
        record: &spec.record,
        last: None,
        broke: false,
        tstart: spec.tstart,
        tstop: spec.tstop,
    };
    let mut next_out = 0usize; // index of the next output time
    let out_time = |k: usize| spec.tstart + k as f64 * spec.tstep;
    let n_out = (((spec.tstop - spec.tstart) / spec.tstep) + 1e-9).floor() as usize + 1;
    if spec.every_step || spec.tstart == 0.0 {
        sink.push(0.0, &y);
        if !spec.every_step {
            next_out = 1;
        }
    } else {
        while next_out < n_out && out_time(next_out) <= 0.0 {
            next_out += 1;
        }
    }

    let mut stats = TranStats {
        accepted: 0,
        rejected: 0,
        newton_iterations: 0,
        factorizations: 0,
        smallest_step: f64::INFINITY,
        largest_step: 0.0,
    };
    let mut t = 0.0f64;
    let mut h = (spec.tstep.min(tmax) * 1e-3).max(hmin * 10.0);
    let mut extra = Extra {
        diag: vec![0.0; n],
        rhs: vec![0.0; n],
        shunt: 0.0,
        floor_ratio: 1e-15 / tol.reltol,
    };
    let mut stop = Stop::Completed;
    let mut slow_steps = 0usize;
    let mut fails_in_row = 0usize;
    let mut last_rate = f64::INFINITY;
    let mut ypred = vec![0.0; nn];
    let mut xpred = vec![0.0; n];
    // SPICE's trtol (default 7) is "the factor by which SPICE overestimates
    // the actual truncation error": the step is chosen so that the estimate
    // stays below trtol·tol. Applied to the Milne estimate, which is the
    // error itself, the same bound gives ngspice's accuracy at equal
    // tolerances (docs/benchmarks.md: errors measured side by side).
    let trfac = o.trtol;
    let f0 = w.lin.stats.factorizations;
    let mut vbuf = vec![0.0; sys.nedges()];
    let mut l_old = energy(&sys, &edges, &y, &mut vbuf);
    let mut l_ref = l_old.abs();
    let mut bdf1_left = 0usize;
    let mut q_prev = 0.0f64;
    // Breakpoints closer than this to a step are that step (SPICE's minimum
    // break distance).
    let brk_eps = 1e-12 * span.max(1e-300);
    let mut q_old = vec![0.0; if sources.voltage { n } else { 0 }];
    let mut q_prv = q_old.clone();
    let mut q_new = q_old.clone();
    let mut after_break = false;
    while t < spec.tstop * (1.0 - 1e-12) {
        // Step limit: every run ends. Stop when maxsteps steps have been
        // attempted, or, checked every 1000 steps, when the rate over the
        // last half of the run (at least 1000 steps) projects more than
        // maxsteps in all: a step that keeps failing and regrowing crawls at
        // a tiny h without ever falling below delmin.
        let attempts = (stats.accepted + stats.rejected) as u64;
        if checkpoints.len() as u64 * 1000 == attempts {
            checkpoints.push(t);
            let m = checkpoints.len() - 1;
            let (a0, t0) = ((m / 2) as u64 * 1000, checkpoints[m / 2]);
            let projected =
                attempts as f64 + (spec.tstop - t) * (attempts - a0) as f64 / (t - t0).max(0.0);
            if !(projected <= max_steps as f64) {
                let reason = if t > t0 {
                    format!(
                        "the transient is crawling: at the rate of its last {} steps ({:.3e} s per step) it would need about {:.2e} steps to reach tstop = {}",
                        attempts - a0,
                        (t - t0) / (attempts - a0) as f64,
                        projected,
                        sncircuit_model::family::num(spec.tstop)
                    )
                } else {
                    format!(
                        "the transient is stuck: its last {} steps did not advance the time",
                        attempts - a0
                    )
                };
                return Err(step_limit(
                    reason,
                    t,
                    h,
                    attempts,
                    max_steps,
                    &cause,
                    &sink.times,
                    &sink.rows,
                ));
            }
        }
        if attempts >= max_steps {
            return Err(step_limit(
                "the transient reached its step limit".into(),
                t,
                h,
                attempts,
                max_steps,
                &cause,
                &sink.times,
                &sink.rows,
            ));
        }
        if t + h > spec.tstop {
            h = spec.tstop - t;
        }
        // Land on the next waveform corner (SPICE's breakpoints).
        let mut at_break = false;
        let h_uncut = h;
        if let Some(b) = sources.next_break(t, brk_eps) {
            if b < spec.tstop && t + h > b - brk_eps {
                h = b - t;
                at_break = true;
            }
        }
        // Order: BDF1 for the first step, BDF2 after.
        let order = if hist.len() >= 2 && bdf1_left == 0 {
            2
        } else {
            1
        };
        let (tn, xn) = (hist[hist.len() - 1].0, hist[hist.len() - 1].1.clone());
        let h1 = if hist.len() >= 2 {
            tn - hist[hist.len() - 2].0
        } else {
            0.0
        };
        // Coefficients: x − a1 x_n − a2 x_{n−1} = h β f.
        let (a1, a2, beta) = if order == 2 {
            let om = h / h1;
            (
                (1.0 + om).powi(2) / (1.0 + 2.0 * om),
                -om * om / (1.0 + 2.0 * om),
                (1.0 + om) / (1.0 + 2.0 * om),
            )
        } else {
            (1.0, 0.0, 1.0)
        };
        // Predictor: polynomial through the history (weights sum to 1).
        predict(
            &hist[hist.len().saturating_sub(order + 1)..],
            t + h,
            &mut xpred,
        );
        let xprev = if order == 2 {
            hist[hist.len() - 2].1.clone()
        } else {
            xn.clone()
        };
        for k in 0..n {
            let d = cap[k] / (h * beta);
            extra.diag[k] = d;
            extra.rhs[k] = d * (a1 * xn[k] + a2 * xprev[k]);
        }
        if sources.voltage {
            // A group's charge is cap·x + Q(t): the history terms of the
            // offsets, and the offsets at the new time, join the right side.
            let tprev = if order == 2 {
                hist[hist.len() - 2].0
            } else {
                tn
            };
            sources.offset_charge(&mut sys, tn, &mut q_old);
            sources.offset_charge(&mut sys, tprev, &mut q_prv);
            sources.offset_charge(&mut sys, t + h, &mut q_new);
            for k in 0..n {
                extra.rhs[k] += (a1 * q_old[k] + a2 * q_prv[k] - q_new[k]) / (h * beta);
            }
        } else if sources.timed() {
            sources.set(&mut sys, t + h);
        }
        if !caps.is_empty() {
            // Floating capacitors: companions from the potentials at the
            // history points (sources at those times), then back to t + h.
            let tprev = if order == 2 {
                hist[hist.len() - 2].0
            } else {
                tn
            };
            sources.set(&mut sys, tn);
            sys.potentials(&xn, &mut yhist);
            sources.set(&mut sys, tprev);
            sys.potentials(&xprev, &mut yhist2);
            sources.set(&mut sys, t + h);
            for (j, &(a, b, cap_f)) in caps.iter().enumerate() {
                let v0 = a1 * (yhist[a] - yhist[b]) + a2 * (yhist2[a] - yhist2[b]);
                edges.funcs[first_cap + j] =
                    std::sync::Arc::new(Companion::new(cap_f / (h * beta), v0));
            }
        }
        let save = st.clone();
        st.x.copy_from_slice(&xpred);
        // v̂ of current-controlled edges from the predicted tensions.
        sys.potentials(&st.x, &mut ypred);
        {
            let mut v = vec![0.0; sys.nedges()];
            sys.tensions(&ypred, &mut v);
            st.vhat.copy_from_slice(&v);
        }
        // Only the cocontent fallback below needs the predictor kept.
        let predicted = edges.all_monotone.then(|| st.clone());
        let mut r = hybrid(&sys, &edges, &mut st, &extra, &tol, opts, &mut w);
        stats.newton_iterations += r.iterations;
        if let (false, Some(predicted)) = (r.converged, predicted) {
            // On monotone networks the implicit step minimises the convex
            // Φ(x) + ‖x − history‖²_C/(2hβ): the cocontent Newton iteration
            // (exact line search) converges from the predictor; then polish.
            st = predicted;
            let rc = cocontent_newton(&sys, &edges, &mut st, &extra, &tol, 30, &mut w);
            stats.newton_iterations += rc.iterations;
            r = hybrid(&sys, &edges, &mut st, &extra, &tol, opts, &mut w);
            stats.newton_iterations += r.iterations;
        }
        if !r.converged {
            st = save;
            stats.rejected += 1;
            log::debug!("reject newton at t={t:.6} h={h:.3e}");
            fails_in_row += 1;
            h *= 0.125;
            cause = format!(
                "; the last rejected step failed in Newton{}",
                blame(c, &sys, &r, &w)
            );
            if h < hmin || fails_in_row > 40 {
                return Err(TranError::StepTooSmall {
                    time: t,
                    step: h,
                    detail: blame(c, &sys, &r, &w),
                    partial: Box::new(Partial {
                        times: std::mem::take(&mut sink.times),
                        rows: std::mem::take(&mut sink.rows),
                    }),
                });
            }
            continue;
        }
        fails_in_row = 0;
        // Local truncation error (Milne device).
        let (ec, ep) = if order == 2 {
            let h2 = if hist.len() >= 3 {
                hist[hist.len() - 2].0 - hist[hist.len() - 3].0
            } else {
                h1
            };
            let ec = h * h * (h + h1).powi(2) / (2.0 * h + h1);
            let ep = if hist.len() >= 3 {
                h * (h + h1) * (h + h1 + h2)
            } else {
                3.0 * ec
            };
            (ec, ep)
        } else {
            // Backward Euler with a linear predictor.
            (h * h, h * (h + h1))
        };
        // Right after a corner the history's ẍ is not the new one: the
        // Milne ratio would dilute the new curvature over the old step.
        // The corrector–predictor difference is then h·(ẋ(t+) − ẋ(t−)) +
        // O(h²ẍ), an upper estimate of the backward-Euler error h²ẍ/2.
        let ratio = if after_break { 1.0 } else { ec / (ec + ep) };
        // Largest ratio of the error estimate to its tolerance, and where.
        let (mut q, mut qk) = (0.0f64, 0usize);
        for k in 0..n {
            if cap[k] == 0.0 {
                continue;
            }
            let lte = ratio * (st.x[k] - xpred[k]).abs();
            let tolk = tol.reltol * st.x[k].abs().max(xn[k].abs()) + tol.vntol;
            let qq = lte / (trfac * tolk);
            if qq > q {
                q = qq;
                qk = k;
            }
        }
        log::debug!(
            "lte t={t:.6} h={h:.3e} q={q:.3} var={qk} x={:.6e} xn={:.6e} pred={:.6e} it={}",
            st.x[qk],
            xn[qk],
            xpred[qk],
            r.iterations
        );
        if hist.len() < 2 {
            // First step: no predictor information yet; accept and grow carefully.
            q = q.min(0.5);
        }
        if q > 1.0 {
            st = save;
            stats.rejected += 1;
            log::debug!("reject lte at t={t:.6} h={h:.3e}");
            let fac = (0.9 * q.powf(-1.0 / (order as f64 + 1.0))).clamp(0.1, 0.9);
            h *= fac;
            let at = node_of_var(c, &sys, qk);
            cause = format!("; the last rejected step failed the truncation-error test at {at}");
            if h < hmin {
                return Err(TranError::StepTooSmall {
                    time: t,
                    step: h,
                    detail: format!("; the truncation error cannot be met at {at}"),
                    partial: Box::new(Partial {
                        times: std::mem::take(&mut sink.times),
                        rows: std::mem::take(&mut sink.rows),
                    }),
                });
            }
            continue;
        }
        // Energy: L = Σ_k G_k(v_k) − (power of current sources) is a
        // Lyapunov function of every single-integrator network
        // (C·ẏ = −∇L), and a backward-Euler step never increases it. BDF2 can
        // (spurious oscillation around finite-time consensus, where ψ is not
        // Lipschitz); such a step is redone with backward Euler.
        let mut y_new = vec![0.0; nn];
        sys.potentials(&st.x, &mut y_new);
        let l_new = energy(&sys, &edges, &y_new, &mut vbuf);
        let allow = 1e-9 * (l_old.abs() + l_new.abs()) + 1e-13 * l_ref;
        // (Time-dependent sources put energy in: no such bound then.)
        if order == 2 && !sources.timed() && caps.is_empty() && l_new > l_old + allow {
            st = save;
            stats.rejected += 1;
            log::debug!("reject energy at t={t:.6} h={h:.3e}");
            bdf1_left = 3;
            continue;
        }
        bdf1_left = bdf1_left.saturating_sub(1);
        l_old = l_new;
        l_ref = l_ref.max(l_new.abs());
        // Accept.
        after_break = false;
        let t_new = t + h;
        stats.accepted += 1;
        stats.smallest_step = stats.smallest_step.min(h);
        stats.largest_step = stats.largest_step.max(h);
        let bound = c.options.divergence;
        let diverged = y_new.iter().any(|v| !(v.abs() <= bound));
        // Outputs inside (t, t_new] (up to the divergence bound).
        if spec.every_step {
            sink.push(t_new, &y_new);
        } else {
            while next_out < n_out && out_time(next_out) <= t_new * (1.0 + 1e-12) {
                let to = out_time(next_out).min(spec.tstop);
                let mut pts: Vec<(f64, &[f64])> = hist
                    .iter()
                    .rev()
                    .take(order)
                    .map(|(tt, xx)| (*tt, xx.as_slice()))
                    .collect();
                pts.insert(0, (t_new, st.x.as_slice()));
                let mut xo = vec![0.0; n];
                interpolate(&pts, to, &mut xo);
                let mut yo = vec![0.0; nn];
                if sources.voltage {
                    sources.set(&mut sys, to);
                    sys.potentials(&xo, &mut yo);
                    sources.set(&mut sys, t_new);
                } else {
                    sys.potentials(&xo, &mut yo);
                }
                if diverged && yo.iter().any(|v| !(v.abs() <= bound)) {
                    break;
                }
                if to >= spec.tstart {
                    sink.push(to, &yo);
                }
                next_out += 1;
            }
        }
        // Rate, divergence, steady state.
        // ‖ẏ‖∞ over this step (the early steady-state stop), and reported
        // as the difference quotient over the last (up to three) accepted
        // steps, which is never larger than the largest of their rates:
        // over the single step shortened to land on tstop, rounding-level
        // motion of a settled network (finite-time edges keep it jittering
        // at ~1e-9 V) would read as a large rate.
        let (t0, x0) = &hist[0];
        let (mut rate, mut window): (f64, f64) = (0.0, 0.0);
        for k in 0..n {
            rate = rate.max((st.x[k] - xn[k]).abs() / h);
            window = window.max((st.x[k] - x0[k]).abs() / (t_new - t0));
        }
        last_rate = window;
        hist.push((t_new, st.x.clone()));
        if hist.len() > 3 {
            hist.remove(0);
        }
        t = t_new;
        if sink.broke {
            stop = Stop::Interrupted { time: t };
            break;
        }
        let big: Vec<usize> = (0..nn)
            .filter(|&k| !(y_new[k].abs() <= c.options.divergence))
            .collect();
        if !big.is_empty() {
            let mut big = big;
            big.sort_by(|a, b| y_new[*b].abs().total_cmp(&y_new[*a].abs()));
            if !spec.every_step && sink.last != Some(t) {
                sink.push(t, &y_new);
            }
            stop = Stop::Diverged {
                time: t,
                nodes: big,
            };
            break;
        }
        if let Some(tl) = spec.steady {
            // Not steady while a waveform corner is still ahead.
            if rate < tl && sources.next_break(t, brk_eps).is_none() {
                slow_steps += 1;
                if slow_steps >= 3 {
                    if !spec.every_step && sink.last != Some(t) {
                        sink.push(t, &y_new);
                    }
                    stop = Stop::SteadyState { time: t };
                    break;
                }
            } else {
                slow_steps = 0;
            }
        }
        // Next step size.
        // PI step-size control (Gustafsson): the integral term is the
        // classical 0.9·q^(−1/(k+1)) damped to exponent 0.7, the
        // proportional term (q_prev/q)^(0.4/(k+1)) slows growth while the
        // error is rising. On `gen random` power-law networks (3000 nodes)
        // it takes 6 % fewer Newton iterations, with 29 % fewer rejected
        // steps and a smaller error than the integral controller alone.
        let kq = order as f64 + 1.0;
        let qq = q.max(1e-4);
        let fac = if q_prev > 0.0 {
            0.9 * qq.powf(-0.7 / kq) * (q_prev / qq).powf(0.4 / kq)
        } else if q > 0.0 {
            0.9 * q.powf(-1.0 / kq)
        } else {
            2.0
        };
        q_prev = qq;
        h = (h * fac.clamp(0.2, 2.0)).min(tmax);
        if h < hmin {
            h = hmin;
        }
        if at_break {
            // A corner: the sources' slopes jump, so ẍ jumps and BDF2's
            // quadratic history is wrong across it (x itself stays C¹).
            // Restart with one backward-Euler step, whose linear predictor
            // stays valid, of a tenth of the step before the cut or of the
            // gap to the next corner (ngspice's rule at a breakpoint).
            if hist.len() > 2 {
                hist.remove(0);
            }
            bdf1_left = bdf1_left.max(1);
            after_break = true;
            let gap = sources
                .next_break(t, brk_eps)
                .map_or(f64::INFINITY, |b| b - t);
            h = (0.1 * h_uncut.min(gap)).max(hmin * 10.0).min(tmax);
            q_prev = 0.0;
        }
    }
    stats.factorizations = w.lin.stats.factorizations - f0;
    let mut yf = vec![0.0; nn];
    sys.potentials(&st.x, &mut yf);
    Ok(TranResult {
        times: sink.times,
        rows: sink.rows,
        final_time: t,
        charge_final: charge(&yf),
        final_potentials: yf,
        final_rate: last_rate,
        stop,
        stats,
        charge_initial,
    })
}

/// `node `NAME``, the first node of unknown `v` (or `unknown v`).
fn node_of_var(c: &Circuit, sys: &System, v: usize) -> String {
    match (0..sys.nnodes).find(|&n| sys.node_var[n] == Some(v as u32)) {
        Some(n) => format!("node `{}`", c.nodes[n].name),
        None => format!("unknown {v}"),
    }
}

#[allow(clippy::too_many_arguments)]
fn step_limit(
    reason: String,
    time: f64,
    step: f64,
    steps: u64,
    limit: u64,
    cause: &str,
    times: &[f64],
    rows: &[Vec<f64>],
) -> TranError {
    TranError::StepLimit {
        time,
        step,
        steps,
        limit,
        reason,
        detail: cause.to_string(),
        partial: Box::new(Partial {
            times: times.to_vec(),
            rows: rows.to_vec(),
        }),
    }
}

fn nn_of(c: &Circuit) -> usize {
    c.nodes.len()
}

/// The network's Lyapunov function at potentials y.
fn energy(sys: &System, edges: &Edges, y: &[f64], v: &mut [f64]) -> f64 {
    sys.tensions(y, v);
    let g: f64 = v
        .iter()
        .enumerate()
        .map(|(k, vk)| edges.cocontent(k, *vk))
        .sum();
    g + sys.source_power(y)
}

/// Lagrange extrapolation of the history to time `t`.
fn predict(hist: &[(f64, Vec<f64>)], t: f64, out: &mut [f64]) {
    let pts: Vec<(f64, &[f64])> = hist.iter().map(|(a, b)| (*a, b.as_slice())).collect();
    interpolate(&pts, t, out);
}

/// Lagrange interpolation through the given points.
pub(crate) fn interpolate(pts: &[(f64, &[f64])], t: f64, out: &mut [f64]) {
    out.iter_mut().for_each(|v| *v = 0.0);
    for (j, (tj, xj)) in pts.iter().enumerate() {
        let mut l = 1.0;
        for (m, (tm, _)) in pts.iter().enumerate() {
            if m != j {
                l *= (t - tm) / (tj - tm);
            }
        }
        for (o, x) in out.iter_mut().zip(xj.iter()) {
            *o += l * x;
        }
    }
}

#[cfg(test)]
mod step_control_tests {
    use super::*;

    fn circuit(text: &str) -> Circuit {
        let p = sncircuit_netlist::parse_str("test.cir", text, None);
        let e = sncircuit_model::elaborate(&p);
        assert!(!e.has_errors(), "{:?}", e.diagnostics);
        e.circuit.unwrap()
    }

    fn spec(c: &Circuit, tstop: f64, y0: Vec<f64>) -> TranSpec {
        TranSpec {
            tstart: 0.0,
            tstop,
            tstep: tstop / 100.0,
            tmax: None,
            initial: y0,
            record: (0..c.nodes.len()).collect(),
            every_step: true,
            steady: None,
        }
    }

    /// `.options maxsteps=20` on a 1 Ω / 1 F discharge that needs ≥ 50
    /// steps (tmax = tstop/50): the run stops after exactly 20 attempts, and
    /// the partial rows it returns follow the closed form e^(−t) within 2e-2
    /// (the error allowed per step is trtol·(reltol·|y| + vntol) ≈ 7e-3).
    #[test]
    fn maxsteps_stops_with_the_rows_so_far() {
        let c = circuit("rc\nR1 a 0 1\n.options maxsteps=20\n.end\n");
        let e = transient(&c, &spec(&c, 10.0, vec![1.0]), Default::default()).unwrap_err();
        let TranError::StepLimit {
            steps,
            limit,
            partial,
            time,
            ..
        } = e
        else {
            panic!("expected a step limit, got {e}");
        };
        assert_eq!((steps, limit), (20, 20));
        assert!(time > 0.0 && time < 10.0, "{time}");
        assert!(partial.times.len() >= 2 && partial.times.len() <= 21);
        assert!(partial.times.windows(2).all(|w| w[0] < w[1]));
        for (t, row) in partial.times.iter().zip(&partial.rows) {
            assert!(
                (row[0] - (-t).exp()).abs() < 2e-2,
                "t = {t}: {} vs {}",
                row[0],
                (-t).exp()
            );
        }
    }

    /// The issue-15 deck whose Newton keeps failing: the step cycles between
    /// 2e-9 and 4e-8 and never falls below delmin, so only the rate
    /// projection ends it (before: it ran for ever). It must stop within the
    /// first few thousand attempts and name a node and an edge.
    #[test]
    fn a_crawling_transient_is_stopped_by_the_rate_projection() {
        let c = circuit(
            "hang\n.model c1 chua(ga=1e12 gb=-0.5)\n.model w1 pwl (-1,-2) (0,0) (1,2)\n\
             R4 a b c1\nR8 a b w1 m=2\nB1 a 0 I={tanh(V(a))+V(a)^3}\nI1 0 a 1m\n.end\n",
        );
        // From the DC operating point, as `sncircuit tran` starts.
        let op = crate::op::operating_point(&c, Default::default()).expect("op");
        let mut s = spec(&c, 1.0, op.potentials);
        s.every_step = false;
        let e = transient(&c, &s, Default::default()).unwrap_err();
        let msg = e.to_string();
        let TranError::StepLimit { steps, time, .. } = e else {
            panic!("expected a step limit, got {msg}");
        };
        assert!(steps <= 10_000, "{msg}");
        assert!(time < 1e-2, "{msg}");
        assert!(
            msg.contains("crawling") && msg.contains("edge there: `r4`"),
            "{msg}"
        );
    }

    #[test]
    fn default_step_limit() {
        assert_eq!(default_max_steps(1.0, 0.02), 1_000_000);
        assert_eq!(default_max_steps(1.0, 1e-6), 10_000_000);
        assert_eq!(default_max_steps(1.0, 0.0), 1_000_000_000_000_000);
    }
}
