//! The step controller: the step size and order, PI control of the step
//! from the truncation-error ratio, rejections (Newton, truncation error,
//! energy), the minimum step, landing on waveform corners, and the budget of
//! steps every run must stay within.

use super::error::Cause;
use super::sources::Sources;
use super::TranSpec;
use sncircuit_model::Options;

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

/// The step about to be tried, as cut to land on tstop or on a corner.
#[derive(Debug, Clone, Copy)]
pub(super) struct Plan {
    /// The step ends on a waveform corner.
    pub at_break: bool,
    /// The step before it was cut to the corner.
    pub h_uncut: f64,
}

/// The step-size state of a run.
pub(super) struct StepControl {
    /// The next step to try.
    pub h: f64,
    hmin: f64,
    tmax: f64,
    tstop: f64,
    /// Breakpoints closer than this to a step are that step (SPICE's
    /// minimum break distance).
    pub brk_eps: f64,
    /// The error ratio of the last accepted step (0: none since a restart).
    q_prev: f64,
    /// Steps still to be taken with backward Euler.
    bdf1_left: usize,
    /// The step just accepted ended on a corner.
    pub after_break: bool,
    /// Newton failures since the last converged step.
    fails_in_row: usize,
    max_steps: u64,
    /// t at every 1000th attempted step, for the rate test of `budget`.
    checkpoints: Vec<f64>,
    /// What made the last step be rejected (reported with a step limit).
    pub cause: Option<Cause>,
}

/// Why a run must stop for its step budget (the message's first words).
pub(super) type OverBudget = String;

impl StepControl {
    /// SPICE's defaults for the spec and options: tmax the smaller of tstep
    /// and (tstop − tstart)/50, delmin = 1e-11·tmax, the first step 10⁻³ of
    /// the output interval.
    pub(super) fn new(spec: &TranSpec, o: &Options) -> StepControl {
        let span = spec.tstop;
        // SPICE's default: the smaller of tstep and (tstop − tstart)/50.
        let tmax = spec
            .tmax
            .unwrap_or_else(|| spec.tstep.min((spec.tstop - spec.tstart) / 50.0))
            .min(span)
            .max(1e-300);
        // SPICE's minimum step, delmin = 1e-11·tmax (ngspice), kept above
        // the resolution of t near tstop (a step below it would not
        // advance t).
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
        StepControl {
            h: (spec.tstep.min(tmax) * 1e-3).max(hmin * 10.0),
            hmin,
            tmax,
            tstop: spec.tstop,
            brk_eps: 1e-12 * span.max(1e-300),
            q_prev: 0.0,
            bdf1_left: 0,
            after_break: false,
            fails_in_row: 0,
            max_steps,
            checkpoints: vec![0.0],
            cause: None,
        }
    }

    /// The step limit in force (`.options maxsteps` or the default).
    pub(super) fn max_steps(&self) -> u64 {
        self.max_steps
    }

    /// Step limit: every run ends. Stop when maxsteps steps have been
    /// attempted, or, checked every 1000 steps, when the rate over the last
    /// half of the run (at least 1000 steps) projects more than maxsteps in
    /// all: a step that keeps failing and regrowing crawls at a tiny h
    /// without ever falling below delmin.
    pub(super) fn budget(&mut self, attempts: u64, t: f64) -> Result<(), OverBudget> {
        let max_steps = self.max_steps;
        if self.checkpoints.len() as u64 * 1000 == attempts {
            self.checkpoints.push(t);
            let m = self.checkpoints.len() - 1;
            let (a0, t0) = ((m / 2) as u64 * 1000, self.checkpoints[m / 2]);
            let projected =
                attempts as f64 + (self.tstop - t) * (attempts - a0) as f64 / (t - t0).max(0.0);
            if !(projected <= max_steps as f64) {
                return Err(if t > t0 {
                    format!(
                        "the transient is crawling: at the rate of its last {} steps ({:.3e} s per step) it would need about {:.2e} steps to reach tstop = {}",
                        attempts - a0,
                        (t - t0) / (attempts - a0) as f64,
                        projected,
                        sncircuit_model::family::num(self.tstop)
                    )
                } else {
                    format!(
                        "the transient is stuck: its last {} steps did not advance the time",
                        attempts - a0
                    )
                });
            }
        }
        if attempts >= max_steps {
            return Err("the transient reached its step limit".into());
        }
        Ok(())
    }

    /// Cuts the step to end at tstop, or on the next waveform corner
    /// (SPICE's breakpoints).
    pub(super) fn plan(&mut self, t: f64, sources: &Sources) -> Plan {
        if t + self.h > self.tstop {
            self.h = self.tstop - t;
        }
        let mut at_break = false;
        let h_uncut = self.h;
        if let Some(b) = sources.next_break(t, self.brk_eps) {
            if b < self.tstop && t + self.h > b - self.brk_eps {
                self.h = b - t;
                at_break = true;
            }
        }
        Plan { at_break, h_uncut }
    }

    /// The order of the next step: 1 (backward Euler) for the first step
    /// (one point of history) and while a restart asks for it, 2 after
    /// (BDF2, or a TR-BDF2 step).
    pub(super) fn order(&self, history_len: usize) -> usize {
        if history_len >= 2 && self.bdf1_left == 0 {
            2
        } else {
            1
        }
    }

    /// The corrector failed: an eighth of the step, taken with backward
    /// Euler (SPICE drops to order 1 after a failed Newton iteration,
    /// dctran.c; a TR-BDF2 stage whose Newton iteration cannot settle, as on
    /// a non-Lipschitz edge at tight reltol, fails at every step size,
    /// where the Euler step converges). True when the step is then below
    /// the minimum, or 40 failures ran in a row (the run stops).
    pub(super) fn reject_newton(&mut self, cause: Cause) -> bool {
        self.fails_in_row += 1;
        self.bdf1_left = self.bdf1_left.max(1);
        self.h *= 0.125;
        self.cause = Some(cause);
        self.h < self.hmin || self.fails_in_row > 40
    }

    /// The corrector converged.
    pub(super) fn converged(&mut self) {
        self.fails_in_row = 0;
    }

    /// The truncation error exceeded its tolerance by the ratio `q` (> 1) at
    /// unknown `var`: the step shrinks by 0.9·q^(−1/(k+1)), within
    /// [0.1, 0.9]. True when the step is then below the minimum.
    pub(super) fn reject_truncation(&mut self, q: f64, order: usize, var: usize) -> bool {
        let fac = (0.9 * q.powf(-1.0 / (order as f64 + 1.0))).clamp(0.1, 0.9);
        self.h *= fac;
        self.cause = Some(Cause::Truncation { var });
        self.h < self.hmin
    }

    /// The order-2 step (BDF2 or TR-BDF2) raised the energy: redo it, and
    /// the next two, with backward Euler.
    pub(super) fn reject_energy(&mut self) {
        self.bdf1_left = 3;
    }

    /// The step passed every test.
    pub(super) fn accept(&mut self) {
        self.bdf1_left = self.bdf1_left.saturating_sub(1);
        self.after_break = false;
    }

    /// The step after an accepted one of order `order` whose error ratio
    /// was `q`.
    ///
    /// PI step-size control (Gustafsson): the integral term is the
    /// classical 0.9·q^(−1/(k+1)) damped to exponent 0.7, the proportional
    /// term (q_prev/q)^(0.4/(k+1)) slows growth while the error is rising.
    /// On `gen random` power-law networks (3000 nodes) it takes 6 % fewer
    /// Newton iterations, with 29 % fewer rejected steps and a smaller
    /// error than the integral controller alone.
    pub(super) fn next(&mut self, q: f64, order: usize) {
        let kq = order as f64 + 1.0;
        let qq = q.max(1e-4);
        let fac = if self.q_prev > 0.0 {
            0.9 * qq.powf(-0.7 / kq) * (self.q_prev / qq).powf(0.4 / kq)
        } else if q > 0.0 {
            0.9 * q.powf(-1.0 / kq)
        } else {
            2.0
        };
        self.q_prev = qq;
        self.h = (self.h * fac.clamp(0.2, 2.0)).min(self.tmax);
        if self.h < self.hmin {
            self.h = self.hmin;
        }
    }

    /// The accepted step ended on a corner at `t`: the sources' slopes
    /// jump, so ẍ jumps and BDF2's quadratic history is wrong across it (x
    /// itself stays C¹). Restart with one backward-Euler step, whose linear
    /// predictor stays valid, of a tenth of the step before the cut or of
    /// the gap to the next corner (ngspice's rule at a breakpoint). The
    /// caller drops the oldest history point. Without `euler` only the
    /// step is cut: TR-BDF2 is one-step and its history term, the charge
    /// rate q̇ = −(network current), is continuous across a corner of the
    /// source values (not across one of a floating capacitor's current:
    /// with floating capacitors the caller asks for the Euler step).
    pub(super) fn restart_at_break(
        &mut self,
        t: f64,
        h_uncut: f64,
        sources: &Sources,
        euler: bool,
    ) {
        if euler {
            self.bdf1_left = self.bdf1_left.max(1);
        }
        self.after_break = true;
        let gap = sources
            .next_break(t, self.brk_eps)
            .map_or(f64::INFINITY, |b| b - t);
        self.h = (0.1 * h_uncut.min(gap))
            .max(self.hmin * 10.0)
            .min(self.tmax);
        self.q_prev = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn control() -> StepControl {
        let spec = TranSpec {
            tstart: 0.0,
            tstop: 1.0,
            tstep: 0.01,
            tmax: None,
            initial: vec![0.0],
            record: vec![0],
            every_step: false,
            steady: None,
        };
        StepControl::new(&spec, &Options::default())
    }

    /// The PI controller grows the step at most twofold, never past tmax
    /// (here tstep = 0.01), and shrinks it when the error ratio rises.
    #[test]
    fn pi_control_is_bounded() {
        let mut s = control();
        let h0 = s.h;
        s.next(0.0, 2);
        assert_eq!(s.h, 2.0 * h0);
        for _ in 0..40 {
            s.next(1e-6, 2);
        }
        assert_eq!(s.h, 0.01);
        s.next(0.5, 2);
        let h = s.h;
        s.next(0.9, 2);
        assert!(s.h < h, "{} !< {h}", s.h);
    }

    /// Nine Newton failures in a row from 1e-5 fall below delmin
    /// (1e-11·tmax = 1e-13), and the cause is kept for the report.
    #[test]
    fn newton_rejections_reach_the_minimum_step() {
        let mut s = control();
        s.h = 1e-5;
        let blame = Cause::Truncation { var: 0 };
        let mut stopped = 0;
        for k in 1..=10 {
            if s.reject_newton(blame) {
                stopped = k;
                break;
            }
        }
        assert_eq!(stopped, 9);
        assert!(matches!(s.cause, Some(Cause::Truncation { var: 0 })));
        s.converged();
        assert_eq!(s.fails_in_row, 0);
    }

    #[test]
    fn default_step_limit() {
        assert_eq!(default_max_steps(1.0, 0.02), 1_000_000);
        assert_eq!(default_max_steps(1.0, 1e-6), 10_000_000);
        assert_eq!(default_max_steps(1.0, 0.0), 1_000_000_000_000_000);
    }
}
