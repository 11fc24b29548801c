//! The output sampler: the step's polynomial interpolated onto the output
//! grid tstart + k·tstep (or every accepted step), and where the samples go
//! (kept in the result, or handed to an observer).

use super::sources::Sources;
use super::{Observer, Partial, Sample, TranSpec};
use crate::interp::interpolate_by;
use crate::system::System;

/// Where output samples go: kept in the result, or handed to an observer
/// (which then owns them: nothing is kept, so memory does not grow with the
/// number of points).
pub(super) struct Sampler<'s, 'o> {
    pub times: Vec<f64>,
    pub rows: Vec<Vec<f64>>,
    observe: Option<Observer<'o>>,
    record: &'s [usize],
    /// The time of the last sample.
    last: Option<f64>,
    /// The observer asked to stop.
    pub broke: bool,
    tstart: f64,
    tstop: f64,
    tstep: f64,
    every_step: bool,
    /// Index of the next output time, and how many there are.
    next_out: usize,
    n_out: usize,
    /// The row handed to the observer (reused).
    row: Vec<f64>,
    /// Interpolated unknowns and potentials at an output time (scratch).
    xo: Vec<f64>,
    yo: Vec<f64>,
}

impl<'s, 'o> Sampler<'s, 'o> {
    /// A sampler for `spec` on a system of `nvar` unknowns and `nnodes`
    /// nodes, with the first sample (t = 0, potentials `y0`) taken when it
    /// is on the grid.
    pub(super) fn new(
        spec: &'s TranSpec,
        observe: Option<Observer<'o>>,
        nvar: usize,
        nnodes: usize,
        y0: &[f64],
    ) -> Sampler<'s, 'o> {
        let n_out = (((spec.tstop - spec.tstart) / spec.tstep) + 1e-9).floor() as usize + 1;
        let mut s = Sampler {
            times: Vec::new(),
            rows: Vec::new(),
            observe,
            record: &spec.record,
            last: None,
            broke: false,
            tstart: spec.tstart,
            tstop: spec.tstop,
            tstep: spec.tstep,
            every_step: spec.every_step,
            next_out: 0,
            n_out,
            row: Vec::with_capacity(spec.record.len()),
            xo: vec![0.0; nvar],
            yo: vec![0.0; nnodes],
        };
        if spec.every_step || spec.tstart == 0.0 {
            s.push(0.0, y0);
            if !spec.every_step {
                s.next_out = 1;
            }
        } else {
            while s.next_out < s.n_out && s.out_time(s.next_out) <= 0.0 {
                s.next_out += 1;
            }
        }
        s
    }

    fn out_time(&self, k: usize) -> f64 {
        self.tstart + k as f64 * self.tstep
    }

    /// Records the potentials `y` at `t`.
    fn push(&mut self, t: f64, y: &[f64]) {
        self.last = Some(t);
        match self.observe.as_mut() {
            Some(f) => {
                self.row.clear();
                self.row.extend(self.record.iter().map(|&k| y[k]));
                let s = Sample {
                    time: t,
                    row: &self.row,
                    tstart: self.tstart,
                    tstop: self.tstop,
                };
                if f(s).is_break() {
                    self.broke = true;
                }
            }
            None => {
                self.times.push(t);
                self.rows.push(self.record.iter().map(|&k| y[k]).collect());
            }
        }
    }

    /// The samples inside (t, t_new] of the step just accepted, interpolated
    /// with the polynomial through its `points` (newest first: the new
    /// point (t_new, x_new), then the stage point or the history points the
    /// step's formula used), up to the divergence `bound` when the step went
    /// beyond it; `y_new`: the potentials at t_new. Leaves the sources at
    /// `t_new`.
    pub(super) fn step(
        &mut self,
        sys: &mut System,
        sources: &Sources,
        points: &[(f64, &[f64])],
        y_new: &[f64],
        diverged: bool,
        bound: f64,
    ) {
        let t_new = points[0].0;
        if self.every_step {
            self.push(t_new, y_new);
            return;
        }
        let point = |j: usize| points[j];
        let npts = points.len();
        while self.next_out < self.n_out && self.out_time(self.next_out) <= t_new * (1.0 + 1e-12) {
            let to = self.out_time(self.next_out).min(self.tstop);
            interpolate_by(npts, point, to, &mut self.xo);
            if sources.voltage {
                sources.set(sys, to);
                sys.potentials(&self.xo, &mut self.yo);
                sources.set(sys, t_new);
            } else {
                sys.potentials(&self.xo, &mut self.yo);
            }
            if diverged && self.yo.iter().any(|v| !(v.abs() <= bound)) {
                break;
            }
            if to >= self.tstart {
                let yo = std::mem::take(&mut self.yo);
                self.push(to, &yo);
                self.yo = yo;
            }
            self.next_out += 1;
        }
    }

    /// A run stopping early at `t` (steady state, divergence) ends with a
    /// sample there, unless it already has one (or samples every step).
    pub(super) fn finish_at(&mut self, t: f64, y: &[f64]) {
        if !self.every_step && self.last != Some(t) {
            self.push(t, y);
        }
    }

    /// The samples kept so far, for an error that ends the run.
    pub(super) fn take_partial(&mut self) -> Box<Partial> {
        Box::new(Partial {
            times: std::mem::take(&mut self.times),
            rows: std::mem::take(&mut self.rows),
        })
    }
}
