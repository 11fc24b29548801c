//! The progress hook of the operating-point solver: an optional observer
//! ([`Dc::observe`]) told, at every Newton iteration and every homotopy
//! step, which strategy is running, its iteration, the KCL residual and,
//! where the amount of work is known, the fraction done. The observer may
//! ask the solver to stop ([`DcError::Stopped`](super::DcError::Stopped)).
//!
//! Without an observer the solver pays one `Option` test per Newton
//! iteration; with one, also a pass over the residual vector (the
//! iteration itself evaluates, factors and solves the whole system).

use super::{Dc, Strategy};
use crate::newton::Work;
use std::ops::ControlFlow;

/// What the operating-point solver is doing, as told to the observer.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Progress {
    /// The strategy running.
    pub strategy: Strategy,
    /// Newton iterations of this strategy so far (every homotopy step's
    /// runs added up).
    pub iterations: usize,
    /// max |KCL residual| (A) over the unknowns at the last evaluation, of
    /// the equations the strategy is solving (with its homotopy terms: the
    /// gmin shunt, the scaled sources, the pseudo-time capacitors).
    pub residual: f64,
    /// The fraction of the strategy's work done, when it is known: source
    /// stepping's source scale λ (0 → 1); gmin stepping's progress of
    /// log(shunt) from its first value to its floor (0 → 1). `None` for
    /// Newton and pseudo-transient continuation, which have no known end.
    pub fraction: Option<f64>,
}

/// The observer: called with the progress at every Newton iteration and
/// after every homotopy step; `ControlFlow::Break` stops the solve.
pub type Observer = Box<dyn FnMut(&Progress) -> ControlFlow<()> + Send>;

/// The observer and what it was last told.
pub(crate) struct Watch {
    observer: Observer,
    now: Progress,
    stop: bool,
}

impl Watch {
    fn tell(&mut self) {
        if (self.observer)(&self.now).is_break() {
            self.stop = true;
        }
    }
}

/// Tells the observer of `w` (if any) that a Newton iteration starts from
/// the state just evaluated; true when it asked to stop. Called by the
/// Newton loops of [`crate::newton`].
#[inline]
pub(crate) fn on_iteration(w: &mut Work) -> bool {
    let Some(watch) = w.watch.as_mut() else {
        return false;
    };
    if watch.stop {
        return true;
    }
    watch.now.iterations += 1;
    watch.now.residual = w.r.iter().fold(0.0f64, |a, r| a.max(r.abs()));
    watch.tell();
    watch.stop
}

impl Dc {
    /// Sets (or with `None` removes) the progress observer of later
    /// [`Dc::solve`] calls.
    pub fn observe(&mut self, observer: Option<Observer>) {
        self.work.watch = observer.map(|observer| Watch {
            observer,
            now: Progress {
                strategy: Strategy::Newton,
                iterations: 0,
                residual: f64::NAN,
                fraction: None,
            },
            stop: false,
        });
    }

    /// Whether the observer asked to stop.
    pub(super) fn stopped(&self) -> bool {
        self.work.watch.as_ref().is_some_and(|w| w.stop)
    }

    /// A strategy starts: its iteration count from zero, its fraction at 0
    /// when `known` (else unknown).
    pub(super) fn progress_start(&mut self, strategy: Strategy, known: bool) {
        if let Some(w) = self.work.watch.as_mut() {
            w.now = Progress {
                strategy,
                iterations: 0,
                residual: f64::NAN,
                fraction: known.then_some(0.0),
            };
            w.tell();
        }
    }

    /// A homotopy step ended: the fraction done is `fraction` (clamped to
    /// [0, 1]) and the residual that of the last evaluation.
    pub(super) fn progress_step(&mut self, fraction: f64, residual: f64) {
        if let Some(w) = self.work.watch.as_mut() {
            w.now.fraction = Some(fraction.clamp(0.0, 1.0));
            w.now.residual = residual;
            w.tell();
        }
    }

    /// What the observer was last told (`None` without an observer).
    pub(super) fn progress_now(&self) -> Option<Progress> {
        self.work.watch.as_ref().map(|w| w.now)
    }
}
