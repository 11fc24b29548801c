//! The homotopy strategies of the operating-point chain ([`Dc::solve`]):
//! plain or cocontent Newton, gmin stepping, source stepping and
//! pseudo-transient continuation, as one table ([`Dc::chain`]) that
//! `solve` runs in order. A new strategy is a routine here and a row in
//! the table.

use super::{Dc, Strategy};
use crate::newton::{cocontent_newton, Extra, Report, State};

/// One row of the chain: a strategy and the routine that runs it from the
/// current state, returning its last report and the iterations it took.
pub(super) struct Homotopy {
    pub(super) strategy: Strategy,
    pub(super) run: fn(&mut Dc) -> (Report, usize),
}

impl Dc {
    /// ngspice's chain, each strategy from the same start: Newton first
    /// (cocontent Newton before it when every edge is monotone, where it
    /// converges from anywhere), then gmin stepping, source stepping and
    /// pseudo-transient continuation.
    pub(super) fn chain(&self) -> [Homotopy; 4] {
        [
            if self.edges.all_monotone {
                Homotopy {
                    strategy: Strategy::CocontentNewton,
                    run: Dc::cocontent_then_newton,
                }
            } else {
                Homotopy {
                    strategy: Strategy::Newton,
                    run: Dc::plain_newton,
                }
            },
            Homotopy {
                strategy: Strategy::GminStepping,
                run: Dc::gmin_stepping,
            },
            Homotopy {
                strategy: Strategy::SourceStepping,
                run: Dc::source_stepping,
            },
            Homotopy {
                strategy: Strategy::PseudoTransient,
                run: Dc::pseudo_transient,
            },
        ]
    }

    /// Hybrid Newton from the current state.
    fn plain_newton(&mut self) -> (Report, usize) {
        let r = self.run(&Extra::default(), self.tol.itl.max(1));
        let it = r.iterations;
        (r, it)
    }

    /// Cocontent Newton (global on monotone networks), then hybrid Newton
    /// from where it ended.
    fn cocontent_then_newton(&mut self) -> (Report, usize) {
        let itl = self.tol.itl.max(1);
        let mut it = cocontent_newton(
            &self.sys,
            &self.edges,
            &mut self.state,
            &Extra::default(),
            &self.tol,
            itl,
            &mut self.work,
        )
        .iterations;
        let r = self.run(&Extra::default(), itl);
        it += r.iterations;
        (r, it)
    }

    /// A shunt conductance on every node, divided down to nothing.
    fn gmin_stepping(&mut self) -> (Report, usize) {
        let mut iters = 0;
        let mut shunt = 0.1 * self.edges.g_ref;
        let floor = (self.tol.gmin * 1e-3).max(1e-15 * self.edges.g_ref);
        let mut extra = Extra {
            shunt,
            ..Extra::default()
        };
        let mut factor = 10.0;
        let mut good: Option<State> = None;
        let mut last = Report::default();
        // Progress: log(shunt) from its first value to the floor.
        let (s0, span) = (shunt, (shunt / floor).ln().max(f64::MIN_POSITIVE));
        for _ in 0..200 {
            extra.shunt = shunt;
            let r = self.run(&extra, self.tol.itl.max(20));
            iters += r.iterations;
            if self.stopped() {
                return (r, iters);
            }
            if r.converged {
                self.progress_step((s0 / shunt).ln() / span, r.residual_abs);
                good = Some(self.state.clone());
                if shunt <= floor {
                    break;
                }
                shunt /= factor;
                if shunt < floor {
                    shunt = floor;
                }
                factor = (factor * 2.0).min(1e3);
            } else {
                match &good {
                    Some(g) => self.state = g.clone(),
                    None => {
                        // Start with a stronger shunt.
                        shunt *= 100.0;
                        if shunt > 1e6 * self.edges.g_ref {
                            return (r, iters);
                        }
                        continue;
                    }
                }
                factor = factor.sqrt();
                if factor < 1.05 {
                    return (r, iters);
                }
                shunt *= factor;
            }
            last = r;
        }
        let _ = last;
        if self.stopped() {
            return (Report::default(), iters);
        }
        let r = self.run(&Extra::default(), self.tol.itl);
        iters += r.iterations;
        (r, iters)
    }

    /// Every source scaled from 0 up to its value.
    fn source_stepping(&mut self) -> (Report, usize) {
        let mut iters = 0;
        let none = Extra::default();
        let mut lam: f64 = 0.0;
        let mut step: f64 = 0.1;
        self.sys.source_scale = 0.0;
        let r = self.run(&none, self.tol.itl);
        iters += r.iterations;
        if !r.converged || self.stopped() {
            self.sys.source_scale = 1.0;
            return (r, iters);
        }
        self.progress_step(0.0, r.residual_abs);
        let mut good = self.state.clone();
        let mut last = r;
        while lam < 1.0 {
            let next = (lam + step).min(1.0);
            self.sys.source_scale = next;
            let r = self.run(&none, self.tol.itl.max(20));
            iters += r.iterations;
            if self.stopped() {
                self.sys.source_scale = 1.0;
                return (r, iters);
            }
            if r.converged {
                lam = next;
                self.progress_step(lam, r.residual_abs);
                good = self.state.clone();
                step = (step * 2.0).min(0.5);
            } else {
                self.state = good.clone();
                step *= 0.25;
                if step < 1e-6 {
                    self.sys.source_scale = 1.0;
                    return (r, iters);
                }
            }
            last = r;
        }
        self.sys.source_scale = 1.0;
        (last, iters)
    }

    /// Pseudo-time steps with a capacitor (or unit) on every unknown until
    /// the step is long enough to drop them.
    fn pseudo_transient(&mut self) -> (Report, usize) {
        let mut iters = 0;
        let n = self.sys.nvar;
        let cap: Vec<f64> = self
            .sys
            .cap
            .iter()
            .map(|c| if *c > 0.0 { *c } else { 1.0 })
            .collect();
        let mut h = 1e-3 * cap.iter().cloned().fold(1.0, f64::min) / self.edges.g_ref.max(1e-300);
        let mut extra = Extra {
            diag: vec![0.0; n],
            rhs: vec![0.0; n],
            shunt: 0.0,
            floor_ratio: 1e-15 / self.tol.reltol,
        };
        let mut last = Report::default();
        for _ in 0..2000 {
            for k in 0..n {
                extra.diag[k] = cap[k] / h;
                extra.rhs[k] = cap[k] / h * self.state.x[k];
            }
            let before = self.state.clone();
            let r = self.run(&extra, 10);
            iters += r.iterations;
            if self.stopped() {
                return (r, iters);
            }
            if r.converged {
                h *= if r.iterations <= 3 { 4.0 } else { 1.5 };
                // Try to finish when the pseudo step is long.
                if h > 1e6 * cap.iter().cloned().fold(0.0, f64::max) / self.edges.g_ref.max(1e-300)
                    || iters % 10 == 0
                {
                    let save = self.state.clone();
                    let fr = self.run(&Extra::default(), 20);
                    iters += fr.iterations;
                    if fr.converged || self.stopped() {
                        return (fr, iters);
                    }
                    self.state = save;
                }
            } else {
                self.state = before;
                h *= 0.25;
                if h < 1e-18 {
                    return (r, iters);
                }
            }
            last = r;
        }
        // Out of pseudo steps: the last converged run solved a pseudo-time
        // step (with its capacitor terms), not the DC equations.
        last.converged = false;
        (last, iters)
    }
}

#[cfg(test)]
mod tests {
    use super::super::{DcError, Progress, Strategy};
    use super::Dc;
    use std::ops::ControlFlow;
    use std::sync::{Arc, Mutex};

    fn circuit(text: &str) -> sncircuit_model::Circuit {
        let p = sncircuit_netlist::parse_str("test.cir", text, None);
        let e = sncircuit_model::elaborate(&p);
        assert!(e.diagnostics.iter().all(|d| !d.is_error()));
        e.circuit.expect("elaborates")
    }

    /// A divider with a power-law edge: every strategy solves it.
    const DECK: &str =
        "progress\nV1 a 0 DC 10\nR1 a b 2\n.model pw power(w=1 alpha=0.5)\nR2 b 0 pw\n.end\n";

    fn recorder() -> (Arc<Mutex<Vec<Progress>>>, super::super::Observer) {
        let seen = Arc::new(Mutex::new(Vec::new()));
        let s = seen.clone();
        let obs: super::super::Observer = Box::new(move |p: &Progress| {
            s.lock().unwrap().push(*p);
            ControlFlow::Continue(())
        });
        (seen, obs)
    }

    /// Source stepping tells the observer λ after every step: 0 at the
    /// start, then non-decreasing (the Newton iterations within a step
    /// repeat the step's λ), taking at least three distinct values and
    /// ending at exactly 1 (the sources at full value). Exact comparisons:
    /// λ is the solver's own sum of steps, its last value the clamp
    /// min(λ + step, 1); no tolerance is involved.
    #[test]
    fn source_stepping_reports_increasing_lambda() {
        let c = circuit(DECK);
        let mut dc = Dc::new(&c, &[], Default::default()).unwrap();
        let (seen, obs) = recorder();
        dc.observe(Some(obs));
        dc.resync();
        dc.progress_start(Strategy::SourceStepping, true);
        let (r, iters) = dc.source_stepping();
        assert!(r.converged);
        let seen = seen.lock().unwrap();
        assert!(seen.iter().all(|p| p.strategy == Strategy::SourceStepping));
        let lam: Vec<f64> = seen.iter().map(|p| p.fraction.unwrap()).collect();
        assert_eq!(lam[0], 0.0);
        assert!(lam.windows(2).all(|w| w[1] >= w[0]), "{lam:?}");
        let mut distinct = lam.clone();
        distinct.dedup();
        assert!(distinct.len() >= 3, "{lam:?}");
        assert_eq!(*lam.last().unwrap(), 1.0);
        // Every Newton iteration was told, numbered from 1.
        let last = seen.last().unwrap();
        assert_eq!(last.iterations, iters);
        assert!(last.residual.is_finite());
    }

    /// The whole chain with an observer gives the same operating point as
    /// without one (bit for bit: the observer only reads), and an observer
    /// that stops at the first iteration ends the solve with
    /// `DcError::Stopped`.
    #[test]
    fn observer_reads_only_and_can_stop() {
        let c = circuit(DECK);
        let plain = Dc::new(&c, &[], Default::default())
            .unwrap()
            .solve()
            .unwrap();
        let mut dc = Dc::new(&c, &[], Default::default()).unwrap();
        let (seen, obs) = recorder();
        dc.observe(Some(obs));
        let watched = dc.solve().unwrap();
        assert_eq!(plain.potentials, watched.potentials);
        assert_eq!(plain.iterations, watched.iterations);
        let n = seen.lock().unwrap().len();
        // The strategy's start, then one call per Newton iteration.
        assert_eq!(n, 1 + watched.iterations, "{:?}", seen.lock().unwrap());
        let mut dc = Dc::new(&c, &[], Default::default()).unwrap();
        dc.observe(Some(Box::new(|p: &Progress| {
            if p.iterations >= 1 {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        })));
        match dc.solve() {
            Err(DcError::Stopped(p)) => assert_eq!(p.iterations, 1),
            other => panic!("expected Stopped, got {other:?}"),
        }
    }
}
