//! Pseudo-arclength continuation in (x, p) for sweeps of networks with
//! non-monotone edges, whose terminal relation may fold.
//!
//! One step of [`Arc::run`]: predictor and bordered corrector with the step
//! halved until it converges ([`Arc::advance`]); a step that turned too far
//! or drifted from its predictor is retried shorter ([`Arc::overshot`]); a
//! sign change of the tangent's p-component is a fold ([`locate_fold`]);
//! the requested values crossed by the step are sampled by Newton at fixed
//! p ([`Arc::sample_crossed`]). Where the corrector stalls (power laws all
//! through zero tension) the sweep crosses to the next value with the mixed
//! Newton iteration and reports the jump ([`Arc::jump`]).

use super::{accepted, finish, notify, record_point, stuck, PointObserver};
use super::{Fold, SweepPoint, SweepResult, SweepSpec};
use crate::op::{Dc, DcError, Form, OpSolution, Tangent};
use crate::system::SweepParam;

/// Runs the pseudo-arclength sweep from the first point's solution.
pub(super) fn arclength(
    dc: &mut Dc,
    spec: &SweepSpec,
    first: OpSolution,
    observe: Option<PointObserver<'_>>,
) -> Result<SweepResult, DcError> {
    let mut arc = Arc::new(dc, spec, &first, observe)?;
    arc.run()?;
    let factorizations = arc.dc.lin_stats().factorizations - arc.f_start;
    Ok(finish(SweepResult {
        points: arc.points,
        folds: arc.folds,
        arclength: true,
        newton_iterations: arc.total_iters,
        factorizations,
        refined_points: arc.refined,
        first,
        max_residual: 0.0,
        max_normalized_residual: 0.0,
        jumps: arc.jumps,
    }))
}

/// How a jump across a stall ended.
enum Jumped {
    /// At or past the end of the range.
    End,
    /// Somewhere inside it: continue from there.
    Inside,
}

/// The state of an arclength sweep.
struct Arc<'d, 'o> {
    dc: &'d mut Dc,
    spec: &'d SweepSpec,
    observe: Option<PointObserver<'o>>,
    p: SweepParam,
    p_start: f64,
    p_end: f64,
    /// +1 when the values increase from first to last, else −1.
    dir: f64,
    span: f64,
    /// The mean spacing of the values: the nominal step length.
    grid_h: f64,
    f_start: usize,
    points: Vec<SweepPoint>,
    folds: Vec<Fold>,
    jumps: Vec<(f64, f64)>,
    branch: usize,
    refined: usize,
    total_iters: usize,
    /// The observer asked to stop.
    broke: bool,
    /// The tangent at the current point.
    tau: Tangent,
    /// The next step length.
    ds: f64,
    /// The parameter at the current point.
    cur_p: f64,
    /// Scratch: unknowns interpolated along a step.
    xs: Vec<f64>,
}

impl<'d, 'o> Arc<'d, 'o> {
    /// Records the first point and takes the tangent there. Everything is
    /// evaluated in the consistent (voltage-controlled) form; the mixed
    /// form is kept for the jumps across a stall.
    fn new(
        dc: &'d mut Dc,
        spec: &'d SweepSpec,
        first: &OpSolution,
        mut observe: Option<PointObserver<'o>>,
    ) -> Result<Arc<'d, 'o>, DcError> {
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
        let points = vec![record_point(
            dc,
            spec,
            p_start,
            0,
            first.iterations,
            first.factorizations,
        )];
        let broke = notify(&mut observe, points.last());
        let f_start = dc.lin_stats().factorizations - first.factorizations;
        dc.set_form(Form::VoltageControlled);
        dc.resync();
        let tau = dc
            .arc_tangent(p, None, dir)
            .ok_or_else(|| stuck(dc, "the Jacobian is singular at the first sweep point"))?;
        let xs = vec![0.0; dc.unknown_count()];
        Ok(Arc {
            dc,
            spec,
            observe,
            p,
            p_start,
            p_end,
            dir,
            span,
            grid_h,
            f_start,
            points,
            folds: Vec::new(),
            jumps: Vec::new(),
            branch: 0,
            refined: 0,
            total_iters: first.iterations,
            broke,
            tau,
            ds: grid_h,
            cur_p: p_start,
            xs,
        })
    }

    /// Steps along the curve until past the end of the range.
    fn run(&mut self) -> Result<(), DcError> {
        let p = self.p;
        let max_steps = 200 * self.spec.values.len().max(10);
        let mut steps = 0;
        while steps < max_steps {
            steps += 1;
            let x0 = self.dc.unknowns().to_vec();
            let p0 = self.cur_p;
            let Some((p1, it)) = self.advance(&x0, p0) else {
                match self.jump(&x0, p0)? {
                    Jumped::End => break,
                    Jumped::Inside => continue,
                }
            };
            let ds_used = self.ds;
            let x1 = self.dc.unknowns().to_vec();
            let new_tau = self.tangent_here()?;
            if self.overshot(&new_tau, (&x0, p0), (&x1, p1), ds_used) {
                self.refined += 1;
                self.ds = 0.5 * ds_used;
                self.dc.restore_unknowns(&x0, p, p0);
                continue;
            }
            // Fold: the p-component of the tangent changes sign.
            if new_tau.p * self.tau.p < 0.0 {
                let fold = locate_fold(
                    self.dc,
                    p,
                    ds_used,
                    (&x0, p0, self.tau.p),
                    (&x1, p1, new_tau.p),
                );
                self.folds.push(fold);
                self.branch += 1;
            }
            self.sample_crossed((&x0, p0), (&x1, p1))?;
            if self.broke {
                break;
            }
            self.dc.restore_unknowns(&x1, p, p1);
            self.tau = new_tau;
            self.cur_p = p1;
            if it <= 4 {
                self.ds = (self.ds * 1.5).min(2.0 * self.grid_h);
            }
            // Done when past the end of the range in the sweep direction.
            if (p1 - self.p_end) * self.dir >= 0.0 {
                break;
            }
            // Left the range backwards on a branch that never returns.
            if (self.p_start - p1) * self.dir > self.span {
                return Err(stuck(
                    self.dc,
                    &format!(
                        "the solution curve turned back at {} and left the range [{}, {}] without reaching {}",
                        self.folds.last().map(|f: &Fold| f.value).unwrap_or(p1),
                        self.p_start,
                        self.p_end,
                        self.p_end
                    ),
                ));
            }
        }
        if !self.broke && (self.cur_p - self.p_end) * self.dir < 0.0 {
            return Err(stuck(
                self.dc,
                &format!(
                    "arclength continuation stopped at {} after {steps} steps without reaching {}",
                    self.cur_p, self.p_end
                ),
            ));
        }
        Ok(())
    }

    /// The tangent at the current state, oriented along the last one.
    fn tangent_here(&mut self) -> Result<Tangent, DcError> {
        let p = self.p;
        self.dc
            .arc_tangent(p, Some(&self.tau), self.dir)
            .ok_or_else(|| stuck(self.dc, "the Jacobian is singular on the solution curve"))
    }

    /// Predictor and corrector from (`x0`, `p0`), halving the step until it
    /// converges: the parameter reached and the corrector's iterations, or
    /// `None` when the step shrank to nothing (a stall). Leaves the state
    /// at the new point.
    fn advance(&mut self, x0: &[f64], p0: f64) -> Option<(f64, usize)> {
        let mut tries = 0;
        loop {
            tries += 1;
            let (reached, it) = self.dc.arc_correct(self.p, x0, p0, &self.tau, self.ds);
            self.total_iters += it;
            if let Some(p1) = reached {
                return Some((p1, it));
            }
            self.refined += 1;
            self.ds *= 0.5;
            self.dc.restore_unknowns(x0, self.p, p0);
            if self.ds < 1e-12 * self.span || tries > 60 {
                return None;
            }
        }
    }

    /// Step control: the curve must not turn by more than ~15° in one step
    /// and the corrector must stay near its predictor, or the corrector may
    /// have landed on another branch (retry with a shorter step).
    fn overshot(
        &self,
        new_tau: &Tangent,
        (x0, p0): (&[f64], f64),
        (x1, p1): (&[f64], f64),
        ds_used: f64,
    ) -> bool {
        let tau = &self.tau;
        let turn = new_tau.dot(tau);
        let drift: f64 = (x1
            .iter()
            .zip(x0)
            .zip(&tau.x)
            .map(|((x, a), t)| (x - a - ds_used * t).powi(2))
            .sum::<f64>()
            + (p1 - p0 - ds_used * tau.p).powi(2))
        .sqrt();
        (turn < 0.966 || drift > 0.5 * ds_used) && ds_used > 1e-9 * self.span
    }

    /// The corrector in voltage-controlled form stalls where power-law
    /// edges (infinite slope at zero tension) all go through zero, as at
    /// ζ = 0 of Algorithm 1. Crosses to the next value with the mixed
    /// (current-controlled) Newton iteration, which is finite there,
    /// accepts it only if it passes the acceptance test, and resumes the
    /// curve from it. A fold between the two values would not be traced:
    /// the jump is reported.
    fn jump(&mut self, x0: &[f64], p0: f64) -> Result<Jumped, DcError> {
        let (p, dir, span) = (self.p, self.dir, self.span);
        let next = self
            .spec
            .values
            .iter()
            .copied()
            .filter(|&g| (g - p0) * dir > 1e-12 * span)
            .min_by(|a, b| ((a - p0) * dir).total_cmp(&((b - p0) * dir)));
        let Some(g) = next else {
            return Err(stuck(
                self.dc,
                &format!("arclength continuation stalled near {p0}"),
            ));
        };
        let dc = &mut *self.dc;
        dc.set_form(Form::Mixed);
        dc.restore_unknowns(x0, p, p0);
        let r = dc.continue_to(p, g, dc.tol().itl.max(20));
        let mut it = r.iterations;
        let mut ok = r.converged && dc.check_state().ok();
        if !ok {
            dc.restore_unknowns(x0, p, g);
            if let Ok(sol) = dc.solve() {
                it += sol.iterations;
                ok = true;
            }
        }
        self.total_iters += it;
        if !ok {
            dc.set_form(Form::VoltageControlled);
            return Err(stuck(
                dc,
                &format!(
                    "arclength continuation stalled near {p0}, and no operating point at the next sweep value {g} was found from there"
                ),
            ));
        }
        self.refined += 1;
        self.jumps.push((p0, g));
        let point = record_point(dc, self.spec, g, self.branch, it, 0);
        self.points.push(point);
        self.broke = self.broke || notify(&mut self.observe, self.points.last());
        self.dc.set_form(Form::VoltageControlled);
        self.dc.resync();
        self.tau = self.tangent_here()?;
        self.cur_p = g;
        self.ds = self.grid_h;
        Ok(if (g - self.p_end) * dir >= 0.0 {
            Jumped::End
        } else {
            Jumped::Inside
        })
    }

    /// Samples the values crossed between p0 and p1 (in the direction of
    /// travel, whatever the order of the values): Newton at each value from
    /// the state interpolated along the step.
    fn sample_crossed(
        &mut self,
        (x0, p0): (&[f64], f64),
        (x1, p1): (&[f64], f64),
    ) -> Result<(), DcError> {
        let p = self.p;
        let going_up = p1 > p0;
        let (lo, hi) = if going_up { (p0, p1) } else { (p1, p0) };
        let mut crossed: Vec<f64> = self
            .spec
            .values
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
        crossed.sort_by(|a, b| {
            if going_up {
                a.total_cmp(b)
            } else {
                b.total_cmp(a)
            }
        });
        let branch = self.branch;
        for g in crossed {
            if self
                .points
                .last()
                .is_some_and(|q: &SweepPoint| q.value == g && q.branch == branch)
            {
                continue;
            }
            let s = (g - p0) / (p1 - p0);
            self.xs
                .iter_mut()
                .zip(x0.iter().zip(x1))
                .for_each(|(x, (a, b))| *x = a + s * (b - a));
            self.dc.restore_unknowns(&self.xs, p, g);
            let r = self.dc.newton(self.dc.tol().itl.max(1));
            self.total_iters += r.iterations;
            if !accepted(self.dc, &r) {
                return Err(stuck(
                    self.dc,
                    &format!(
                        "the sweep value {g} on branch {branch} of the solution curve did not converge to an accepted operating point"
                    ),
                ));
            }
            let point = record_point(
                self.dc,
                self.spec,
                g,
                branch,
                r.iterations,
                r.factorizations,
            );
            self.points.push(point);
            self.broke = self.broke || notify(&mut self.observe, self.points.last());
        }
        Ok(())
    }
}

/// Locates the turning point inside a step of arclength `len` whose end
/// tangents point opposite ways in p: dp/ds is interpolated linearly along
/// the step, and p(s) integrated to its extremum (accurate to O(len²)).
/// `a` and `b` are the ends (unknowns, p, p-component of the tangent).
fn locate_fold(
    dc: &mut Dc,
    p: SweepParam,
    len: f64,
    a: (&[f64], f64, f64),
    b: (&[f64], f64, f64),
) -> Fold {
    let (xa, pa, ta) = a;
    let (xb, _pb, tb) = b;
    let sigma = (len * ta / (ta - tb)).clamp(0.0, len);
    let pfold = pa + ta * sigma + (tb - ta) * sigma * sigma / (2.0 * len.max(1e-300));
    let frac = if len > 0.0 { sigma / len } else { 0.5 };
    let x: Vec<f64> = xa.iter().zip(xb).map(|(u, v)| u + frac * (v - u)).collect();
    Fold {
        value: pfold,
        response: dc.response_at(p, x, pfold),
    }
}
