//! DC operating points: Newton first, then a homotopy chain (gmin stepping,
//! source stepping, pseudo-transient continuation), as ngspice does — but
//! with the hybrid and cocontent Newton iterations of [`crate::newton`].

use crate::linsys::{BackendChoice, LinError, LinSolver, LinStats};
use crate::newton::{
    cocontent_newton, evaluate, hybrid, Edges, Extra, HybridOpts, Report, State, Tol, Work,
};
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
    GminStepping,
    SourceStepping,
    PseudoTransient,
    /// Continuation from the previous sweep point.
    Continuation,
}

impl Strategy {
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

/// A DC problem: the system, its edges and reusable state.
pub struct Dc {
    pub sys: System,
    pub edges: Edges,
    pub tol: Tol,
    pub work: Work,
    pub state: State,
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
        })
    }

    pub fn lin_stats(&self) -> LinStats {
        self.work.lin.stats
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
        self.work.mark_unfactored();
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

    /// One hybrid Newton run from the current state.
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

    /// Solves the operating point from the current state with the full
    /// strategy chain.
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
        // ngspice's chain, each strategy from the same start. Every one of
        // them ends in `accept`, the same acceptance test at the state it
        // returns.
        let chain = [
            if self.edges.all_monotone {
                Strategy::CocontentNewton
            } else {
                Strategy::Newton
            },
            Strategy::GminStepping,
            Strategy::SourceStepping,
            Strategy::PseudoTransient,
        ];
        for (j, strategy) in chain.into_iter().enumerate() {
            if j > 0 {
                self.state = start.clone();
            }
            let earlier = self.rejected.take();
            let (r, it) = self.run_strategy(strategy);
            total_iters += it;
            let ok = self.accept(&r);
            let mut a = attempt(strategy, &r, it);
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
                return Ok(self.solution(strategy, total_iters, f0, &r, attempts));
            }
            last = Some(match last {
                None => r,
                Some(l) => pick(l, r),
            });
        }
        let last = last.unwrap_or_default();
        let is = self.sys.isource_values();
        if let Some(b) =
            crate::feasible::bottleneck_in(&self.topo, &self.node_names, &self.edge_names, &is)
        {
            let mut f = self.failure(&last, attempts, &b.to_string());
            f.message = b.to_string();
            return Err(DcError::NoConvergence(Box::new(f)));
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
        Err(DcError::NoConvergence(Box::new(
            self.failure(&last, attempts, &what),
        )))
    }

    /// Runs one strategy of the chain from the current state; returns its
    /// last report and the iterations it took.
    fn run_strategy(&mut self, strategy: Strategy) -> (Report, usize) {
        let itl = self.tol.itl.max(1);
        match strategy {
            Strategy::CocontentNewton | Strategy::Newton => {
                let mut it = 0;
                if strategy == Strategy::CocontentNewton {
                    it += cocontent_newton(
                        &self.sys,
                        &self.edges,
                        &mut self.state,
                        &Extra::default(),
                        &self.tol,
                        itl,
                        &mut self.work,
                    )
                    .iterations;
                }
                let r = self.run(&Extra::default(), itl);
                it += r.iterations;
                (r, it)
            }
            Strategy::GminStepping => self.gmin_stepping(),
            Strategy::SourceStepping => self.source_stepping(),
            Strategy::PseudoTransient => self.pseudo_transient(),
            Strategy::Continuation => {
                let r = self.polish(false, itl);
                let it = r.iterations;
                (r, it)
            }
        }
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
        for _ in 0..200 {
            extra.shunt = shunt;
            let r = self.run(&extra, self.tol.itl.max(20));
            iters += r.iterations;
            if r.converged {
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
        let r = self.run(&Extra::default(), self.tol.itl);
        iters += r.iterations;
        (r, iters)
    }

    fn source_stepping(&mut self) -> (Report, usize) {
        let mut iters = 0;
        let none = Extra::default();
        let mut lam: f64 = 0.0;
        let mut step: f64 = 0.1;
        self.sys.source_scale = 0.0;
        let r = self.run(&none, self.tol.itl);
        iters += r.iterations;
        if !r.converged {
            self.sys.source_scale = 1.0;
            return (r, iters);
        }
        let mut good = self.state.clone();
        let mut last = r;
        while lam < 1.0 {
            let next = (lam + step).min(1.0);
            self.sys.source_scale = next;
            let r = self.run(&none, self.tol.itl.max(20));
            iters += r.iterations;
            if r.converged {
                lam = next;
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
            if r.converged {
                h *= if r.iterations <= 3 { 4.0 } else { 1.5 };
                // Try to finish when the pseudo step is long.
                if h > 1e6 * cap.iter().cloned().fold(0.0, f64::max) / self.edges.g_ref.max(1e-300)
                    || iters % 10 == 0
                {
                    let save = self.state.clone();
                    let fr = self.run(&Extra::default(), 20);
                    iters += fr.iterations;
                    if fr.converged {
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

    /// A continuation step from a polynomial predictor: `x` and `i` are the
    /// unknowns and edge currents extrapolated from earlier points (free:
    /// no linear solve). Current-controlled edges start at v̂ = ψ⁻¹(i): their
    /// currents, not their tensions, are smooth in the parameter. The guess
    /// is used when its merit beats the last solution's; otherwise this is
    /// [`Dc::continue_to`] (tangent predictor).
    pub fn continue_from(
        &mut self,
        p: SweepParam,
        value: f64,
        x: &[f64],
        i: &[f64],
        max_iter: usize,
    ) -> Report {
        let p0 = self.sys.param(p);
        self.sys.set_param(p, value);
        if self.zero_is_exact() {
            self.sys.set_param(p, p0);
            return self.continue_to(p, value, max_iter);
        }
        let old = self.state.clone();
        let mo = self.merit_here();
        self.state.x.copy_from_slice(x);
        for k in 0..self.sys.nedges() {
            if self.edges.cc[k] {
                if let Some(vh) = self.edges.inverse(k, i[k]).filter(|v| v.is_finite()) {
                    self.state.vhat[k] = vh;
                }
            }
        }
        let mg = self.merit_here();
        log::debug!("extrapolated predictor: merit {mg:.3e} (last solution {mo:.3e})");
        if !(mg < mo) {
            self.state = old;
            self.sys.set_param(p, p0);
            return self.continue_to(p, value, max_iter);
        }
        self.polish(self.reuse_ok, max_iter)
    }

    /// The merit of the current state at the current parameter.
    fn merit_here(&mut self) -> f64 {
        crate::newton::merit_at(
            &self.sys,
            &self.edges,
            &mut self.state,
            &Extra::default(),
            &self.tol,
            &mut self.work,
        )
    }

    /// Hybrid Newton from a predicted state (continuation); remembers whether
    /// the factorisation is worth reusing at the next point.
    fn polish(&mut self, reuse: bool, max_iter: usize) -> Report {
        let r = hybrid(
            &self.sys,
            &self.edges,
            &mut self.state,
            &Extra::default(),
            &self.tol,
            HybridOpts {
                max_iter: max_iter.max(1),
                reuse,
                min_iter: 1,
                current_test: true,
            },
            &mut self.work,
        );
        self.reuse_ok = r.converged && r.iterations <= 3;
        r
    }

    /// Continuation step: from the current (converged) state, move the
    /// parameter to `value` with a tangent predictor and correct.
    pub fn continue_to(&mut self, p: SweepParam, value: f64, max_iter: usize) -> Report {
        let p0 = self.sys.param(p);
        let none = Extra::default();
        let opts = HybridOpts {
            max_iter: max_iter.max(1),
            reuse: self.reuse_ok,
            min_iter: 1,
            current_test: true,
        };
        self.sys.set_param(p, value);
        if self.zero_is_exact() {
            self.set_zero();
            let r = hybrid(
                &self.sys,
                &self.edges,
                &mut self.state,
                &none,
                &self.tol,
                HybridOpts {
                    reuse: false,
                    ..opts
                },
                &mut self.work,
            );
            self.reuse_ok = false;
            return r;
        }
        self.sys.set_param(p, p0);
        let dp = value - p0;
        let old = self.state.clone();
        // Tangent predictor: J t = −∂F/∂p with the slopes at the current state.
        // At an exactly zero state (degenerate for power laws) the tangent is
        // meaningless; start from the state itself.
        let degenerate =
            self.state.x.iter().all(|v| *v == 0.0) && self.state.vhat.iter().all(|v| *v == 0.0);
        let _ = evaluate(
            &self.sys,
            &self.edges,
            &mut self.state,
            &none,
            &mut self.work,
        );
        let mut ok_tangent = !degenerate && self.work.is_factored() && self.reuse_ok;
        if !degenerate && !ok_tangent {
            ok_tangent =
                crate::newton::factor(&self.sys, &none, self.tol.gmin.max(1e-300), &mut self.work)
                    .is_ok();
        }
        if ok_tangent && dp != 0.0 {
            let mut dy = vec![0.0; self.sys.nnodes];
            self.sys.potentials_dparam(p, &mut dy);
            let mut fp = vec![0.0; self.sys.nvar];
            self.sys.residual_dparam(p, &self.work.g, &dy, &mut fp);
            for v in fp.iter_mut() {
                *v = -*v;
            }
            if self.work.lin.solve(&mut fp).is_ok() && fp.iter().all(|v| v.is_finite()) {
                let mut dv = vec![0.0; self.sys.nedges()];
                self.sys.tensions(&dy, &mut dv);
                for k in 0..self.sys.nedges() {
                    if self.edges.cc[k] {
                        let dvk = dv[k] + self.sys.dtension(k, &fp);
                        let i = self.work.i[k] + self.work.g[k] * dvk * dp;
                        if let Some(vh) = self.edges.inverse(k, i) {
                            self.state.vhat[k] = vh;
                        }
                    }
                }
                for k in 0..self.sys.nvar {
                    self.state.x[k] += dp * fp[k];
                }
            }
        }
        self.sys.set_param(p, value);
        // Keep the prediction only if it is a better start than the old state.
        if ok_tangent {
            let predicted = self.state.clone();
            let mp = self.merit_here();
            self.state = old.clone();
            let mo = self.merit_here();
            if mp <= mo {
                self.state = predicted;
            }
        }
        self.polish(ok_tangent, max_iter)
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
