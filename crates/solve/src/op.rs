//! DC operating points: Newton first, then a homotopy chain (gmin stepping,
//! source stepping, pseudo-transient continuation), as ngspice does — but
//! with the hybrid and cocontent Newton iterations of [`crate::newton`].
//!
//! [`Dc`] owns a DC problem (its system, edges and iterate) behind a small
//! API. This module holds the problem, the strategy chain of [`Dc::solve`],
//! the acceptance test and the failure report; the strategies themselves
//! are in `homotopy` (one table), and the continuation steps the sweeps
//! are made of in [`continuation`].

pub mod continuation;
mod homotopy;
pub mod progress;

pub use continuation::{Form, Tangent};
pub use progress::{Observer, Progress};

use crate::linsys::{BackendChoice, LinError, LinSolver, LinStats};
use crate::newton::{evaluate, hybrid, Edges, Extra, HybridOpts, Report, State, Tol, Work};
use crate::system::{Pin, SweepParam, System, SystemError};
use crate::verify::{self, DcState, Kcl, Topology};
use sncircuit_model::Circuit;

/// The strategy that produced an operating point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Strategy {
    /// Hybrid Newton from the initial guess.
    Newton,
    /// Cocontent Newton (global, monotone networks) then hybrid Newton.
    CocontentNewton,
    /// A shunt conductance on every node, stepped down to nothing.
    GminStepping,
    /// Every source ramped from zero to its value.
    SourceStepping,
    /// Pseudo-time stepping with a capacitance on every unknown.
    PseudoTransient,
    /// Continuation from the previous sweep point.
    Continuation,
}

impl Strategy {
    /// The strategy's name in messages and JSON.
    pub fn name(self) -> &'static str {
        match self {
            Strategy::Newton => "newton",
            Strategy::CocontentNewton => "cocontent-newton",
            Strategy::GminStepping => "gmin-stepping",
            Strategy::SourceStepping => "source-stepping",
            Strategy::PseudoTransient => "pseudo-transient",
            Strategy::Continuation => "continuation",
        }
    }
}

/// One strategy tried and how it ended.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Attempt {
    pub strategy: Strategy,
    pub converged: bool,
    pub iterations: usize,
    pub residual_abs: f64,
}

/// An operating point.
#[derive(Debug, Clone, serde::Serialize)]
pub struct OpSolution {
    /// Node potentials (V).
    pub potentials: Vec<f64>,
    /// Edge tensions v_k = y(a) − y(b) (V).
    pub tensions: Vec<f64>,
    /// Edge flows μ_k (A), from a to b.
    pub flows: Vec<f64>,
    /// Current delivered by each voltage source out of its + terminal (A).
    /// SPICE's `i(V)` is the negative of this.
    pub source_currents: Vec<f64>,
    /// Total cocontent Σ_k ∫₀^{v_k} ψ_k.
    pub cocontent: f64,
    pub strategy: Strategy,
    pub iterations: usize,
    pub factorizations: usize,
    /// max |KCL residual| (A) over the circuit's nodes, recomputed at the
    /// returned state ([`crate::verify`]).
    pub residual_abs: f64,
    /// max over nodes of the KCL residual relative to the largest current
    /// at that node.
    pub residual_rel: f64,
    /// The acceptance test at the returned state: worst normalised KCL
    /// residual |Σ i| / (reltol·max|i| + abstol) over nodes and worst
    /// normalised branch error over edges, both ≤ 1.
    pub kcl: Kcl,
    /// max |v − ψ⁻¹(μ)| over current-controlled edges (V).
    pub branch_mismatch: f64,
    pub tolerances: Tol,
    pub pins: Vec<Pin>,
    /// Nodes of hanging blocks that carry no current at DC, set exactly to
    /// the potential of the node they hang from.
    pub collapsed_nodes: usize,
    pub attempts: Vec<Attempt>,
}

/// Why a DC problem has no operating point (or could not be set up).
#[derive(Debug, Clone, thiserror::Error)]
pub enum DcError {
    #[error("{0}")]
    System(#[from] SystemError),
    #[error("{0}")]
    Linear(#[from] LinError),
    #[error("component {nodes} has no DC path to ground, but its current sources inject a net {net:e} A: there is no DC operating point")]
    NetInjection { nodes: String, net: f64 },
    #[error("{0}")]
    NoConvergence(Box<Failure>),
    /// The progress observer ([`Dc::observe`]) asked to stop; what it was
    /// last told.
    #[error("stopped during {} (iteration {}, KCL residual {:.3e} A)", .0.strategy.name(), .0.iterations, .0.residual)]
    Stopped(Progress),
}

/// What a failed solve tried and where it stuck.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Failure {
    pub message: String,
    pub residual_abs: f64,
    pub worst_nodes: Vec<(String, f64)>,
    pub worst_edges: Vec<(String, f64)>,
    pub attempts: Vec<Attempt>,
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "{}", self.message)?;
        write!(f, "  final KCL residual: {:.3e} A", self.residual_abs)?;
        if !self.worst_nodes.is_empty() {
            let v: Vec<String> = self
                .worst_nodes
                .iter()
                .map(|(n, r)| format!("{n} ({r:.2e} A)"))
                .collect();
            write!(f, "\n  worst nodes: {}", v.join(", "))?;
        }
        if !self.worst_edges.is_empty() {
            let v: Vec<String> = self
                .worst_edges
                .iter()
                .map(|(n, r)| format!("{n} ({r:.2e} V)"))
                .collect();
            write!(f, "\n  worst edges (branch mismatch): {}", v.join(", "))?;
        }
        if self.attempts.is_empty() {
            return Ok(());
        }
        let t: Vec<String> = self
            .attempts
            .iter()
            .map(|a| {
                format!(
                    "{} ({} iterations, residual {:.2e})",
                    a.strategy.name(),
                    a.iterations,
                    a.residual_abs
                )
            })
            .collect();
        write!(f, "\n  tried: {}", t.join("; "))
    }
}

/// A DC problem: the system, its edges and the iterate, with the strategy
/// chain that solves it ([`Dc::solve`]) and the continuation steps that
/// move it along a source parameter ([`continuation`]).
pub struct Dc {
    sys: System,
    edges: Edges,
    tol: Tol,
    work: Work,
    state: State,
    /// Names for messages.
    node_names: Vec<String>,
    edge_names: Vec<String>,
    isrc_terms: Vec<(Option<usize>, Option<usize>)>,
    /// Whether the last continuation step converged quickly enough for its
    /// factorisation to be worth reusing at the next one.
    reuse_ok: bool,
    /// Potentials beyond this bound are not accepted as an operating point
    /// (`.options divergence`): they mean the equations have no bounded solution.
    bound: f64,
    /// Set when a converged iterate was rejected for exceeding `bound`.
    unbounded: Option<(usize, f64)>,
    /// The circuit's incidence, for the acceptance test.
    topo: Topology,
    /// Set when a converged iterate failed the acceptance test.
    rejected: Option<Kcl>,
    /// The current-controlled flags as built, while [`Form::VoltageControlled`]
    /// is in force (set on the first switch).
    mixed_cc: Option<Vec<bool>>,
    /// ∂y/∂p of the last parameter tangent (one per node).
    dy: Vec<f64>,
}

impl Dc {
    /// Builds the problem. `prefer_root` nodes become references of
    /// floating components when possible.
    pub fn new(c: &Circuit, prefer_root: &[usize], backend: BackendChoice) -> Result<Dc, DcError> {
        let sys = System::new_dc(c, prefer_root)?;
        let tol = Tol::dc(&c.options);
        let mut edges = Edges::new(c, &tol);
        edges.fixed_tension_is_monotone(&sys);
        let lin = LinSolver::new(sys.pattern.clone(), backend)?;
        let work = Work::new(&sys, lin);
        let state = State {
            x: vec![0.0; sys.nvar],
            vhat: vec![0.0; sys.nedges()],
        };
        let dy = vec![0.0; sys.nnodes];
        Ok(Dc {
            sys,
            edges,
            tol,
            work,
            state,
            node_names: c.nodes.iter().map(|n| n.name.clone()).collect(),
            edge_names: c.edges.iter().map(|e| e.name.clone()).collect(),
            isrc_terms: c
                .isources
                .iter()
                .map(|s| (s.pos.node(), s.neg.node()))
                .collect(),
            reuse_ok: false,
            bound: c.options.divergence,
            unbounded: None,
            topo: Topology::new(c),
            rejected: None,
            mixed_cc: None,
            dy,
        })
    }

    /// The linear solver's counters (factorisations, solves).
    pub fn lin_stats(&self) -> LinStats {
        self.work.lin.stats
    }

    /// The tolerances in force.
    pub fn tol(&self) -> &Tol {
        &self.tol
    }

    /// Whether every edge is monotone: the operating point is then unique
    /// for every source value, and cocontent Newton converges from anywhere.
    pub fn all_monotone(&self) -> bool {
        self.edges.all_monotone
    }

    /// The number of unknowns.
    pub fn unknown_count(&self) -> usize {
        self.sys.nvar
    }

    /// The number of edges.
    pub fn edge_count(&self) -> usize {
        self.sys.nedges()
    }

    /// The unknowns of the iterate.
    pub fn unknowns(&self) -> &[f64] {
        &self.state.x
    }

    /// Node potentials (V) of the last evaluation (after [`Dc::check_state`]
    /// or a Newton run: at the current state).
    pub fn potentials(&self) -> &[f64] {
        &self.work.y
    }

    /// Edge flows (A) of the last evaluation.
    pub fn flows(&self) -> &[f64] {
        &self.work.i
    }

    /// The value of a source parameter.
    pub fn param(&self, p: SweepParam) -> f64 {
        self.sys.param(p)
    }

    /// Sets a source parameter (the state is kept).
    pub fn set_param(&mut self, p: SweepParam, value: f64) {
        self.sys.set_param(p, value);
    }

    /// The sweep response at the last evaluation: for a voltage source the
    /// current it delivers out of its + terminal, for a current source the
    /// voltage across it (+ minus −).
    pub fn response(&self, p: SweepParam) -> f64 {
        match p {
            SweepParam::VSource(i) => self.sys.source_currents(&self.work.i)[i],
            SweepParam::ISource(i) => {
                let (a, b) = self.isrc_terms[i];
                let pot = |t: Option<usize>| t.map(|k| self.work.y[k]).unwrap_or(0.0);
                pot(a) - pot(b)
            }
        }
    }

    /// A copy of the iterate, to [`Dc::restore`] later.
    pub fn snapshot(&self) -> State {
        self.state.clone()
    }

    /// Restores a saved iterate at parameter value `value`; the next Newton
    /// run factors afresh.
    pub fn restore(&mut self, s: &State, p: SweepParam, value: f64) {
        self.state.clone_from(s);
        self.sys.set_param(p, value);
        self.mark_unfactored();
    }

    /// Restores saved unknowns at parameter value `value`, with every v̂ at
    /// its node tension ([`Dc::resync`]); the next Newton run factors afresh.
    pub fn restore_unknowns(&mut self, x: &[f64], p: SweepParam, value: f64) {
        self.state.x.copy_from_slice(x);
        self.sys.set_param(p, value);
        self.resync();
        self.mark_unfactored();
    }

    /// Forgets the factorisation held by the linear solver.
    fn mark_unfactored(&mut self) {
        self.work.mark_unfactored();
    }

    /// Sets the unknowns from node potentials (a guess); v̂ from tensions.
    pub fn set_guess(&mut self, y: &[f64]) {
        for (n, &yn) in y.iter().enumerate() {
            if let Some(v) = self.sys.node_var[n] {
                // Root potential = node potential minus its offset: use the
                // first node seen of each group.
                self.state.x[v as usize] = yn;
            }
        }
        // Correct for offsets: x = y(node) − offset(node).
        let mut y0 = vec![0.0; self.sys.nnodes];
        let zero = vec![0.0; self.sys.nvar];
        self.sys.potentials(&zero, &mut y0);
        for (n, &yn) in y.iter().enumerate() {
            if let Some(v) = self.sys.node_var[n] {
                self.state.x[v as usize] = yn - y0[n];
            }
        }
        self.resync();
    }

    /// Whether x = 0 is an exact solution: every source is zero and every
    /// edge has ψ(0) = 0. (At such points power-law networks are degenerate —
    /// zero currents at infinite slopes — and Newton would only creep.)
    pub fn zero_is_exact(&self) -> bool {
        let s = self.sys.source_scale;
        self.sys.vsrc.iter().all(|v| v * s == 0.0)
            && self.sys.isrc.iter().all(|v| v * s == 0.0)
            && self.edges.funcs.iter().all(|f| f.eval(0.0) == 0.0)
    }

    /// Sets the exact zero solution (see [`Dc::zero_is_exact`]).
    pub fn set_zero(&mut self) {
        self.state.x.iter_mut().for_each(|v| *v = 0.0);
        self.state.vhat.iter_mut().for_each(|v| *v = 0.0);
        self.mark_unfactored();
    }

    /// Makes every v̂ equal to its node tension.
    pub fn resync(&mut self) {
        let mut y = vec![0.0; self.sys.nnodes];
        let mut v = vec![0.0; self.sys.nedges()];
        self.sys.potentials(&self.state.x, &mut y);
        self.sys.tensions(&y, &mut v);
        self.state.vhat.copy_from_slice(&v);
    }

    fn check_injection(&self, c_pins: &[Pin]) -> Result<(), DcError> {
        for p in c_pins {
            let set: std::collections::HashSet<usize> = p.nodes.iter().copied().collect();
            let mut net = 0.0;
            let mut scale: f64 = 0.0;
            for (s, &(a, b)) in self.isrc_terms.iter().enumerate() {
                let val = self.sys.isrc[s] * self.sys.source_scale;
                if a.is_some_and(|a| set.contains(&a)) {
                    net -= val;
                    scale = scale.max(val.abs());
                }
                if b.is_some_and(|b| set.contains(&b)) {
                    net += val;
                    scale = scale.max(val.abs());
                }
            }
            if net.abs() > self.tol.abstol + 1e-12 * scale {
                let names: Vec<&str> = p
                    .nodes
                    .iter()
                    .take(8)
                    .map(|&i| self.node_names[i].as_str())
                    .collect();
                return Err(DcError::NetInjection {
                    nodes: format!(
                        "{{{}{}}}",
                        names.join(", "),
                        if p.nodes.len() > 8 { ", …" } else { "" }
                    ),
                    net,
                });
            }
        }
        Ok(())
    }

    /// One hybrid Newton run from the current state with homotopy terms.
    fn run(&mut self, extra: &Extra, max_iter: usize) -> Report {
        let opts = HybridOpts {
            max_iter,
            reuse: false,
            min_iter: 1,
            current_test: true,
        };
        hybrid(
            &self.sys,
            &self.edges,
            &mut self.state,
            extra,
            &self.tol,
            opts,
            &mut self.work,
        )
    }

    /// One hybrid Newton run from the current state on the DC equations,
    /// factoring afresh (at most `max_iter` iterations).
    pub fn newton(&mut self, max_iter: usize) -> Report {
        self.run(&Extra::default(), max_iter)
    }

    /// Solves the operating point from the current state with the full
    /// strategy chain (the table in `op/homotopy.rs`), each strategy from the same start.
    /// Every one of them ends in `accept`, the same acceptance test at the
    /// state it returns.
    pub fn solve(&mut self) -> Result<OpSolution, DcError> {
        let pins = self.sys.pins.clone();
        self.check_injection(&pins)?;
        if self.zero_is_exact() {
            self.set_zero();
        }
        self.resync();
        self.rejected = None;
        let mut attempts = Vec::new();
        let start = self.state.clone();
        let f0 = self.work.lin.stats.factorizations;
        let mut total_iters = 0;
        let mut last: Option<Report> = None;
        for (j, h) in self.chain().into_iter().enumerate() {
            if j > 0 {
                self.state = start.clone();
            }
            let earlier = self.rejected.take();
            self.progress_start(
                h.strategy,
                matches!(
                    h.strategy,
                    Strategy::GminStepping | Strategy::SourceStepping
                ),
            );
            let (r, it) = (h.run)(self);
            if self.stopped() {
                self.sys.source_scale = 1.0;
                return Err(DcError::Stopped(
                    self.progress_now().expect("an observer stopped the solve"),
                ));
            }
            total_iters += it;
            let ok = self.accept(&r);
            let mut a = attempt(h.strategy, &r, it);
            match self.rejected {
                Some(k) if !ok => {
                    // Report what the test found, not what the iteration claimed.
                    a.converged = false;
                    a.residual_abs = k.residual_abs;
                }
                _ => self.rejected = earlier,
            }
            attempts.push(a);
            if ok {
                return Ok(self.solution(h.strategy, total_iters, f0, &r, attempts));
            }
            last = Some(match last {
                None => r,
                Some(l) => pick(l, r),
            });
        }
        Err(self.no_convergence(last.unwrap_or_default(), attempts))
    }

    /// The error when every strategy failed: a bottleneck that rules the
    /// operating point out, potentials beyond `.options divergence`, a
    /// rejected iterate, or plain failure.
    fn no_convergence(&mut self, last: Report, attempts: Vec<Attempt>) -> DcError {
        let is = self.sys.isource_values();
        if let Some(b) =
            crate::feasible::bottleneck_in(&self.topo, &self.node_names, &self.edge_names, &is)
        {
            let mut f = self.failure(&last, attempts, &b.to_string());
            f.message = b.to_string();
            return DcError::NoConvergence(Box::new(f));
        }
        let what = match self.unbounded {
            Some((n, v)) => format!(
                "no DC operating point found: the iterations converge only to potentials beyond ±{:e} V (V({}) = {v:e}); the equations may have no bounded solution (e.g. a negative resistance cancelling a positive one)",
                self.bound, self.node_names[n]
            ),
            None => match self.rejected {
                Some(k) => format!(
                    "no DC operating point found: the best converged iterate failed the acceptance test (KCL within reltol·max|i| + abstol at every node{}: worst {:.3e} times the tolerance{})",
                    if k.branch_normalized > 1.0 { ", and every branch equation" } else { "" },
                    k.worst_normalized.max(k.branch_normalized),
                    k.worst_node
                        .map(|n| format!(" at node {}", self.node_names[n]))
                        .unwrap_or_default()
                ),
                None => "no DC operating point found".to_string(),
            },
        };
        DcError::NoConvergence(Box::new(self.failure(&last, attempts, &what)))
    }

    /// A converged run is accepted only if its potentials are bounded and
    /// the state passes the acceptance test ([`Dc::check_state`]).
    fn accept(&mut self, r: &Report) -> bool {
        if !r.converged {
            return false;
        }
        let worst = self
            .work
            .y
            .iter()
            .enumerate()
            .fold((0usize, 0.0f64), |acc, (k, v)| {
                if v.abs() > acc.1.abs() {
                    (k, *v)
                } else {
                    acc
                }
            });
        if worst.1.abs() > self.bound {
            self.unbounded = Some(worst);
            return false;
        }
        let k = self.check_state();
        if !k.ok() {
            log::debug!("acceptance: converged iterate rejected: {k:?}");
            self.rejected = Some(k);
            return false;
        }
        true
    }

    /// The acceptance test ([`crate::verify`]) at the current state, with no
    /// homotopy terms: KCL at every circuit node from the flows and source
    /// currents that would be reported, and every edge's branch equation.
    /// Leaves the state evaluated in `work`.
    pub fn check_state(&mut self) -> Kcl {
        let none = Extra::default();
        if evaluate(
            &self.sys,
            &self.edges,
            &mut self.state,
            &none,
            &mut self.work,
        )
        .is_some()
        {
            return Kcl::failed();
        }
        let vs = self.sys.source_currents(&self.work.i);
        let is = self.sys.isource_values();
        verify::check(
            &self.topo,
            &self.tol,
            &DcState {
                potentials: &self.work.y,
                flows: &self.work.i,
                vsource_currents: &vs,
                isource_values: &is,
            },
            &self.edges.cc,
        )
    }

    /// A failure report at the current state: its residual and worst nodes
    /// are recomputed there (with no homotopy terms), not taken from the
    /// last Newton run, which may have solved a homotopy's equations.
    pub fn failure(&mut self, r: &Report, attempts: Vec<Attempt>, what: &str) -> Failure {
        let kcl = self.check_state();
        let mut message = what.to_string();
        if let Some((k, v)) = r.nonfinite_edge {
            message = format!(
                "{what}: edge `{}` gives a current that is not finite at tension {v:e} V (outside the domain of its expression?)",
                self.edge_names[k]
            );
        } else if let Some(e) = &r.linear_error {
            message = format!("{what}: {e}");
        }
        // Worst nodes from the last evaluation.
        let mut nodes: Vec<(usize, f64)> = self
            .work
            .r
            .iter()
            .enumerate()
            .map(|(k, r)| (k, r.abs()))
            .collect();
        nodes.sort_by(|a, b| b.1.total_cmp(&a.1));
        let var_name = |v: usize| -> String {
            let ns: Vec<&str> = (0..self.sys.nnodes)
                .filter(|&n| self.sys.node_var[n] == Some(v as u32))
                .take(3)
                .map(|n| self.node_names[n].as_str())
                .collect();
            ns.join("+")
        };
        let worst_nodes = nodes
            .iter()
            .take(3)
            .filter(|x| x.1 > 0.0)
            .map(|&(k, r)| (var_name(k), r))
            .collect();
        let mut es: Vec<(usize, f64)> = (0..self.sys.nedges())
            .filter(|&k| self.edges.cc[k])
            .map(|k| (k, (self.work.v[k] - self.state.vhat[k]).abs()))
            .collect();
        es.sort_by(|a, b| b.1.total_cmp(&a.1));
        let worst_edges = es
            .iter()
            .take(3)
            .filter(|x| x.1 > 0.0)
            .map(|&(k, m)| (self.edge_names[k].clone(), m))
            .collect();
        Failure {
            message,
            // At the same state as the worst nodes.
            residual_abs: kcl.residual_abs,
            worst_nodes,
            worst_edges,
            attempts,
        }
    }

    /// The solution at the current state (after a converged run).
    pub fn solution(
        &mut self,
        strategy: Strategy,
        iterations: usize,
        f0: usize,
        r: &Report,
        attempts: Vec<Attempt>,
    ) -> OpSolution {
        let kcl = self.check_state();
        let w = &self.work;
        let flows = w.i.clone();
        let cocontent = (0..self.sys.nedges())
            .map(|k| self.edges.cocontent(k, w.v[k]))
            .sum();
        OpSolution {
            potentials: w.y.clone(),
            tensions: w.v.clone(),
            source_currents: self.sys.source_currents(&flows),
            flows,
            cocontent,
            strategy,
            iterations,
            factorizations: self.work.lin.stats.factorizations - f0,
            residual_abs: kcl.residual_abs,
            residual_rel: kcl.residual_rel,
            kcl,
            branch_mismatch: r.mismatch,
            tolerances: self.tol,
            pins: self.sys.pins.clone(),
            collapsed_nodes: self.sys.collapsed,
            attempts,
        }
    }

    /// A failure report at the current state for a continuation that
    /// stopped: the residual is that of the last evaluation.
    pub fn failure_here(&mut self, what: &str) -> Failure {
        let r = Report {
            residual_abs: self.work.r.iter().fold(0.0, |a, b| a.max(b.abs())),
            ..Report::default()
        };
        self.failure(&r, vec![], what)
    }
}

fn attempt(strategy: Strategy, r: &Report, iterations: usize) -> Attempt {
    Attempt {
        strategy,
        converged: r.converged,
        iterations,
        residual_abs: r.residual_abs,
    }
}

fn pick(a: Report, b: Report) -> Report {
    if b.residual_abs.is_finite()
        && (b.residual_abs < a.residual_abs || !a.residual_abs.is_finite())
    {
        b
    } else {
        a
    }
}

/// Convenience: the operating point of a circuit.
pub fn operating_point(c: &Circuit, backend: BackendChoice) -> Result<OpSolution, DcError> {
    let mut dc = Dc::new(c, &[], backend)?;
    dc.solve()
}
