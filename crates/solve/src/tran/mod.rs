//! Transient simulation of the RC network C·ẏ = −E·ψ(Eᵀy) + sources.
//!
//! TR-BDF2 (γ = 2 − √2, module `trbdf2`) by default, or with `.options
//! method=gear` variable-step BDF2 (SPICE's Gear-2); both start with
//! backward Euler. Each stage solves the discretised nodal equations with
//! the hybrid Newton iteration (power-law edges in current-controlled
//! form), reusing the symbolic factorisation, and stands only when its state
//! passes KCL on the max|i| scale, recomputed (`Corrector::verify`). The
//! local truncation error is TR-BDF2's divided difference of the rates
//! (filtered by the iteration matrix), or for BDF2 the Milne device — the
//! difference between the polynomial predictor and the corrector, scaled by
//! the ratio of their error constants for the actual step sizes — held
//! below `trtol·(reltol·|y| + vntol)` per node. Outputs on the requested
//! grid are interpolated with the quadratic through the step's points.
//!
//! Because every edge current leaves one node and enters another, 1ᵀ·KCL = 0
//! and BDF conserves Σ C_i y_i exactly (the predictor is a combination of
//! past states with weights summing to one, and each Newton step solves the
//! linear part exactly), so the charge drift is at rounding level: a free,
//! sharp check on the integrator.
//!
//! One job per submodule, in the order a step uses them (after ngspice's
//! nicomcof.c, nipred.c, niiter.c and cktterr.c):
//! - `control`: the step controller (size and order, PI control, the
//!   Newton, truncation-error and energy rejections, the minimum step,
//!   corners, the step budget);
//! - `bdf`: the variable-step BDF coefficients and error constants;
//! - `predictor`: the polynomial extrapolation of the history;
//! - `corrector`: the discretised equations and their Newton solve with the
//!   cocontent fallback (and what to blame when it fails);
//! - `lte`: the truncation-error estimate (Milne device);
//! - `trbdf2`: TR-BDF2's constants, second-stage formula and error
//!   estimate; `rates`: the node rates ẏ at an accepted point;
//! - `energy`: the Lyapunov-function test that sends BDF2 and TR-BDF2
//!   steps back to backward Euler;
//! - `sampler`: interpolation onto the output grid, and where rows go;
//! - `history`, `sources`, `companion`: the ring of accepted points, the
//!   waveforms, the floating capacitors' companion edges;
//! - `observe`: the optional per-accepted-step hook (potentials and the
//!   step's discretised rates, for branch currents and `.meas`);
//! - `result`, `error`: what a run returns (with the steady-state and
//!   charge checks) and how it fails.

mod bdf;
mod companion;
mod control;
mod corrector;
mod energy;
mod error;
mod history;
mod lte;
mod observe;
mod predictor;
mod rates;
mod result;
mod sampler;
mod sources;
mod trbdf2;

pub use control::default_max_steps;
pub use error::{Partial, TranError};
pub use observe::{Step, StepObserver};
pub use result::{conserves_charge, ChargeBalance, Stop, TranResult, TranStats};

use crate::linsys::{BackendChoice, LinSolver};
use crate::newton::{Edges, Report, State, Tol, Work};
use crate::system::System;
use bdf::Bdf;
use companion::FloatingCaps;
use control::StepControl;
use corrector::{Blame, Corrector, RateAt};
use energy::{energy, EnergyGuard};
use error::{node_of_var, Cause};
use history::History;
use result::{diverging, SteadyWatch};
use sampler::Sampler;
use sncircuit_model::{Circuit, Method};
use sources::Sources;
use trbdf2::GAMMA;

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
    transient_stepped(c, spec, backend, observe, None)
}

/// [`transient_observed`], also handing the initial point and every
/// accepted step to `on_step` (when given): the potentials of all nodes
/// and the step's own discretised rates ẏ ([`Step`]), before the output
/// samples of that step. Used for branch currents and for `.meas` on the
/// accepted time points.
pub fn transient_stepped(
    c: &Circuit,
    spec: &TranSpec,
    backend: BackendChoice,
    observe: Option<Observer<'_>>,
    mut on_step: Option<StepObserver<'_>>,
) -> Result<TranResult, TranError> {
    let (with_caps, mut caps) = match FloatingCaps::attach(c, spec.tstep) {
        Some((t, f)) => (Some(t), Some(f)),
        None => (None, None),
    };
    let c: &Circuit = with_caps.as_ref().unwrap_or(c);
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
    let edges = Edges::new(c, &tol);
    let lin = LinSolver::new(sys.pattern.clone(), backend)?;
    let mut w = Work::new(&sys, lin);
    let (n, nn) = (sys.nvar, sys.nnodes);
    let mut st = State {
        x: sys.unknowns_from(&spec.initial),
        vhat: vec![0.0; sys.nedges()],
    };
    let mut ctl = StepControl::new(spec, o);
    let mut y = vec![0.0; nn];
    sys.potentials(&st.x, &mut y);
    sys.tensions(&y, &mut st.vhat);
    let charge = |y: &[f64]| -> f64 {
        c.nodes
            .iter()
            .zip(y)
            .map(|(nd, v)| nd.capacitance * v)
            .sum()
    };
    let charge_initial = charge(&y);
    // --- per-accepted-step hook (branch currents, .meas): the initial point, at rest.
    let mut rates = on_step.as_ref().map(|_| observe::Rates::new(nn));
    if let (Some(f), Some(r)) = (on_step.as_mut(), rates.as_ref()) {
        f(Step {
            time: 0.0,
            potentials: &y,
            rates: &r.rates,
            isources: &sys.isrc,
        });
    }
    // --- end of hook
    let mut hist = History::new(0.0, &st.x);
    let mut sampler = Sampler::new(spec, observe, n, nn, &y);
    let mut corr = Corrector::new(&sys, &tol, &st, sources.voltage);
    let mut stats = TranStats::new();
    let mut steady = SteadyWatch::new(spec.steady);
    let mut t = 0.0f64;
    let mut stop = Stop::Completed;
    let mut last_rate = f64::INFINITY;
    let mut xpred = vec![0.0; n];
    let f0 = w.lin.stats.factorizations;
    let mut vbuf = vec![0.0; sys.nedges()];
    let mut guard = EnergyGuard::new(energy(&sys, &edges, &y, &mut vbuf));
    let trbdf2 = o.method == Method::TrBdf2;
    // The TR-BDF2 stage point of the step being tried.
    let mut xg = vec![0.0; n];
    // Scratch of TR-BDF2's error estimate.
    let mut est = vec![0.0; n];
    // Solves the stage set up in `corr` and `st` and checks its state
    // (`accept_stage`): the Newton iterations taken, or, when the stage
    // does not stand, a Newton rejection of the step (`continue`, or the
    // error that ends the run).
    macro_rules! solve_stage {
        ($h:expr) => {{
            let h = $h;
            let r = corr.solve(&sys, &edges, &mut st, &tol, &mut w, &mut stats);
            let iterations = r.iterations;
            if let Err(r) = accept_stage(r, &corr, &mut sys, &edges, &mut st, &tol, &mut w) {
                let (sys, r, w) = (&sys, &r, &w);
                let rej = Rejection { t, h, c, sys, r, w };
                if let Some(e) = rej.apply(&mut corr, &mut st, &mut stats, &mut ctl, &mut sampler) {
                    return Err(e);
                }
                continue;
            }
            iterations
        }};
    }
    // `y` now holds the potentials of the step being tried.
    while t < spec.tstop * (1.0 - 1e-12) {
        let attempts = (stats.accepted + stats.rejected) as u64;
        if let Err(reason) = ctl.budget(attempts, t) {
            return Err(TranError::StepLimit {
                time: t,
                step: ctl.h,
                steps: attempts,
                limit: ctl.max_steps(),
                reason,
                detail: ctl.cause.map(|k| k.render(c, &sys)).unwrap_or_default(),
                partial: sampler.take_partial(),
            });
        }
        let plan = ctl.plan(t, &sources);
        let (h, order) = (ctl.h, ctl.order(hist.len()));
        let tr = trbdf2 && order == 2;
        let t_new = t + h;
        // The formula of the step's last stage (BDF2 or backward Euler).
        // At acceptance `rates::LastStage` describes it: for TR-BDF2 its
        // points are (t + γh, xg) and hist.back(0), its step (1 − γ)h;
        // otherwise hist.back(0) and bdf.previous(&hist), step h.
        let bdf = if tr {
            // Trapezoidal stage to t + γh.
            let (hg, tg) = (GAMMA * h, t + GAMMA * h);
            predictor::predict(&hist, 2, tg, &mut xpred);
            corr.stamp_trap(&mut sys, &sources, caps.as_mut(), hist.back(0), hg, tg);
            corr.begin(&sys, &mut st, &xpred);
            solve_stage!(h);
            corr.capture_rate(&st.x, &w.r, RateAt::Stage);
            xg.copy_from_slice(&st.x);
            // BDF2 stage over (t, t + γh, t + h), from the quadratic
            // through the stage point, the step start and the point before.
            let bdf = trbdf2::second_stage(h);
            {
                let pts = [
                    (tg, xg.as_slice()),
                    hist.back(0),
                    hist.back(hist.len().min(2) - 1),
                ];
                let npts = if hist.len() >= 2 { 3 } else { 2 };
                crate::interp::interpolate(&pts[..npts], t_new, &mut xpred);
            }
            corr.stamp(
                &mut sys,
                &sources,
                caps.as_mut(),
                (tg, &xg),
                hist.back(0),
                &bdf,
                h - hg,
                t_new,
            );
            corr.restart(&sys, &mut st, &xpred);
            bdf
        } else {
            let bdf = Bdf::new(order, h, hist.h1());
            predictor::predict(&hist, order, t_new, &mut xpred);
            corr.stamp(
                &mut sys,
                &sources,
                caps.as_mut(),
                hist.back(0),
                bdf.previous(&hist),
                &bdf,
                h,
                t_new,
            );
            corr.begin(&sys, &mut st, &xpred);
            bdf
        };
        let iterations = solve_stage!(h);
        ctl.converged();
        if trbdf2 {
            corr.capture_rate(&st.x, &w.r, RateAt::End);
        }
        let lte = if tr {
            let xn = hist.back(0).1;
            let (rates, cap) = (corr.rates(), corr.cap());
            lte::estimate_trbdf2(
                h, rates, cap, &st.x, xn, &tol, o.trtol, &mut w.lin, &mut est,
            )
        } else {
            let step = lte::Step {
                bdf: &bdf,
                h,
                hist: &hist,
                after_break: ctl.after_break,
            };
            lte::estimate(&step, corr.cap(), &st.x, &xpred, &tol, o.trtol)
        };
        log::debug!(
            "lte t={t:.6} h={h:.3e} tr={tr} q={:.3} var={} x={:.6e} xn={:.6e} it={}",
            lte.q,
            lte.var,
            st.x[lte.var.min(n.saturating_sub(1))],
            hist.back(0).1[lte.var.min(n.saturating_sub(1))],
            iterations
        );
        // First step: no predictor information yet; accept and grow carefully.
        let q = if hist.len() < 2 {
            lte.q.min(0.5)
        } else {
            lte.q
        };
        if q > 1.0 {
            corr.restore(&mut st);
            stats.rejected += 1;
            log::debug!("reject lte at t={t:.6} h={h:.3e}");
            if ctl.reject_truncation(q, order, lte.var) {
                return Err(TranError::StepTooSmall {
                    time: t,
                    step: ctl.h,
                    detail: format!(
                        "; the truncation error cannot be met at {}",
                        node_of_var(c, &sys, lte.var)
                    ),
                    partial: sampler.take_partial(),
                });
            }
            continue;
        }
        sys.potentials(&st.x, &mut y);
        let l_new = energy(&sys, &edges, &y, &mut vbuf);
        // (Time-dependent sources and floating capacitors put energy in: no
        // such bound then.) A BDF2 or TR-BDF2 step that raises it is redone
        // with backward Euler, which never does (module `energy`).
        if order == 2 && !sources.timed() && caps.is_none() && guard.rises(l_new) {
            corr.restore(&mut st);
            stats.rejected += 1;
            log::debug!("reject energy at t={t:.6} h={h:.3e}");
            ctl.reject_energy();
            continue;
        }
        ctl.accept();
        guard.accept(l_new);
        let t_new = t + h;
        stats.accepted += 1;
        stats.smallest_step = stats.smallest_step.min(h);
        stats.largest_step = stats.largest_step.max(h);
        let bound = c.options.divergence;
        let diverged = y.iter().any(|v| !(v.abs() <= bound));
        // --- per-accepted-step hook: the step's own rates (the formula of
        // its last stage, `rates::LastStage`), before its samples.
        if let (Some(f), Some(r)) = (on_step.as_mut(), rates.as_mut()) {
            let last = if tr {
                rates::LastStage {
                    end: (t_new, &st.x),
                    newest: (t + GAMMA * h, &xg),
                    prev: hist.back(0),
                    bdf,
                    h: h - GAMMA * h,
                }
            } else {
                rates::LastStage {
                    end: (t_new, &st.x),
                    newest: hist.back(0),
                    prev: bdf.previous(&hist),
                    bdf,
                    h,
                }
            };
            last.node_rates(&mut sys, &sources, &mut r.scratch, &mut r.rates);
            f(Step {
                time: t_new,
                potentials: &y,
                rates: &r.rates,
                isources: &sys.isrc,
            });
        }
        // --- end of hook
        // Outputs inside (t, t_new] (up to the divergence bound), from the
        // quadratic through the step's points: t, t + γh, t + h for
        // TR-BDF2, the history points of its formula otherwise.
        {
            let new = (t_new, st.x.as_slice());
            let pts = if tr {
                [new, (t + GAMMA * h, xg.as_slice()), hist.back(0)]
            } else {
                [new, hist.back(0), hist.back(hist.len().min(2) - 1)]
            };
            let npts = if tr { 3 } else { 1 + order.min(hist.len()) };
            sampler.step(&mut sys, &sources, &pts[..npts], &y, diverged, bound);
        }
        if trbdf2 {
            corr.accept_rate();
            if let Some(f) = caps.as_mut() {
                f.record(&sys, &st.x);
            }
        }
        // ‖ẏ‖∞ over this step (the early steady-state stop), and reported
        // as the difference quotient over the last (up to three) accepted
        // steps, which is never larger than the largest of their rates:
        // over the single step shortened to land on tstop, rounding-level
        // motion of a settled network (finite-time edges keep it jittering
        // at ~1e-9 V) would read as a large rate.
        let ((t0, x0), xn) = (hist.get(0), hist.back(0).1);
        let (mut rate, mut window): (f64, f64) = (0.0, 0.0);
        for k in 0..n {
            rate = rate.max((st.x[k] - xn[k]).abs() / h);
            window = window.max((st.x[k] - x0[k]).abs() / (t_new - t0));
        }
        last_rate = window;
        hist.push(t_new, &st.x);
        t = t_new;
        if sampler.broke {
            stop = Stop::Interrupted { time: t };
            break;
        }
        if let Some(nodes) = diverging(&y, bound) {
            sampler.finish_at(t, &y);
            stop = Stop::Diverged { time: t, nodes };
            break;
        }
        if steady.settled(rate, || sources.next_break(t, ctl.brk_eps).is_some()) {
            sampler.finish_at(t, &y);
            stop = Stop::SteadyState { time: t };
            break;
        }
        ctl.next(q, order);
        if plan.at_break {
            if hist.len() > 2 {
                hist.drop_oldest();
            }
            ctl.restart_at_break(t, plan.h_uncut, &sources, !trbdf2 || caps.is_some());
        }
    }
    stats.factorizations = w.lin.stats.factorizations - f0;
    sys.potentials(&st.x, &mut y);
    Ok(TranResult {
        times: sampler.times,
        rows: sampler.rows,
        final_time: t,
        charge_final: charge(&y),
        final_potentials: y,
        final_rate: last_rate,
        stop,
        stats,
        charge_initial,
    })
}

/// A stage's Newton run `r` ended at `st`: the stage stands only when the
/// run converged and the state passes the acceptance test of
/// [`Corrector::verify`], recomputed there (KCL on the max|i| scale). `Err`
/// carries the report to blame (for a failed test: the unknown where it
/// fails, with the residual recomputed there).
fn accept_stage(
    r: Report,
    corr: &Corrector,
    sys: &mut System,
    edges: &Edges,
    st: &mut State,
    tol: &Tol,
    w: &mut Work,
) -> Result<(), Report> {
    if !r.converged {
        return Err(r);
    }
    let (q, at) = corr.verify(sys, edges, st, tol, w);
    if q <= 1.0 {
        return Ok(());
    }
    log::debug!("kcl check fails: {q:.3e} at {at:?}");
    Err(Report {
        converged: false,
        worst_var: at,
        worst_edge: None,
        residual_abs: at.map_or(f64::INFINITY, |k| w.r[k].abs()),
        ..r
    })
}

/// A stage that did not stand: the step is undone and the controller cuts
/// it (a Newton rejection).
struct Rejection<'a> {
    t: f64,
    h: f64,
    c: &'a Circuit,
    sys: &'a System,
    r: &'a Report,
    w: &'a Work,
}

impl Rejection<'_> {
    /// Undoes the step and shrinks it; the error that ends the run when the
    /// step is then too small.
    fn apply(
        &self,
        corr: &mut Corrector,
        st: &mut State,
        stats: &mut TranStats,
        ctl: &mut StepControl,
        sampler: &mut Sampler<'_, '_>,
    ) -> Option<TranError> {
        corr.restore(st);
        stats.rejected += 1;
        log::debug!("reject newton at t={:.6} h={:.3e}", self.t, self.h);
        let blame = Blame::of(self.sys, self.r, self.w);
        ctl.reject_newton(Cause::Newton(blame))
            .then(|| TranError::StepTooSmall {
                time: self.t,
                step: ctl.h,
                detail: blame.render(self.c, self.sys),
                partial: sampler.take_partial(),
            })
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
}
