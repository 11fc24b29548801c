//! Newton's method for the nodal equations, in two flavours.
//!
//! **Hybrid (mixed) Newton** — the workhorse. Most edges are evaluated at the
//! tension their nodes give them (voltage-controlled). Edges whose slope is
//! unbounded (w·sgn(v)|v|^α with α < 1 at v = 0) are solved in their
//! current-controlled form: each keeps an evaluation tension v̂ with current
//! i = ψ(v̂); after a linear solve its new current is the linearised current
//! i + ψ'(v̂)(v − v̂) and v̂ ← ψ⁻¹(i). This is exactly Newton's method on the
//! mixed system (KCL in the edge currents, branch equations v = ψ⁻¹(i)),
//! whose Jacobian stays finite where ψ' is infinite: plain Newton on such an
//! edge multiplies the error by (1 − 1/α) each step and diverges for α < ½.
//! Convergence is declared, as in SPICE, when every unknown's KCL residual is
//! below `reltol·Σ|currents| + abstol`, every current-controlled edge's
//! tension agrees with ψ⁻¹(i) within `reltol·|v| + vntol`, and the last step
//! moved no unknown by more than `reltol·|x| + vntol`. Steps are damped by a
//! backtracking line search on the tolerance-weighted residual norm, and a
//! Levenberg–Marquardt shift handles singular Jacobians (dead zones leave
//! nodes floating).
//!
//! **Cocontent Newton** — for networks whose edges are all monotone, the
//! operating point minimises the total cocontent Φ(y) = Σ_k G_k(v_k) − (power
//! injected by current sources) subject to KVL (paper: the cocontent lemma and
//! the proposition after it). Φ is convex, the Jacobian is its Hessian, and
//! an exact line search along the Newton direction (φ'(t) = r(x+tΔx)·Δx is
//! monotone in t) makes every iteration decrease Φ: convergence is global.
//! It is used to reach the basin of the solution from a cold start before the
//! hybrid iteration polishes the result.
//!
//! ## Layout
//! - [`edges`](Edges): the edge kernels, ψ, ψ', ψ⁻¹ and G of each edge
//!   (an inlined power law or the family's own function) and each edge's
//!   treatment (voltage- or current-controlled, monotone);
//! - `nodal`: the nodal equations at an iterate ([`evaluate`]) and the
//!   factorisation of their Jacobian ([`factor`]);
//! - `converge`: the convergence tests (residual tests, SPICE's
//!   device-current test, the step test) and the residual merit;
//! - `relax`: local nodal relaxation of what the device-current test left
//!   unsettled;
//! - `hybrid` ([`hybrid`]) and `cocontent` ([`cocontent_newton`]): the two
//!   Newton methods;
//! - here: the types they share ([`Tol`], [`Extra`], [`State`], [`Work`],
//!   [`Report`]).

mod cocontent;
mod converge;
mod edges;
mod hybrid;
mod nodal;
mod relax;

pub use cocontent::cocontent_newton;
pub use converge::{merit_at, DC_RESIDUAL_MARGIN};
pub use edges::Edges;
pub use hybrid::{hybrid, HybridOpts};
pub use nodal::{evaluate, factor};

use crate::linsys::LinSolver;
use crate::system::System;
use sncircuit_model::Options;

/// Tolerances with SPICE meanings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Tol {
    /// Relative tolerance of currents, potentials and steps.
    pub reltol: f64,
    /// Absolute current tolerance (A).
    pub abstol: f64,
    /// Absolute voltage tolerance (V).
    pub vntol: f64,
    /// Smallest conductance added to the Jacobian's diagonal (S).
    pub gmin: f64,
    /// Newton iteration limit.
    pub itl: usize,
}

impl Tol {
    /// The DC tolerances of a circuit's options (`itl1` as the limit).
    pub fn dc(o: &Options) -> Tol {
        Tol {
            reltol: o.reltol,
            abstol: o.abstol,
            vntol: o.vntol,
            gmin: o.gmin,
            itl: o.itl1,
        }
    }
}

/// Terms added to the nodal equations by homotopies and integrators:
/// residual_v += diag_v·x_v − rhs_v + shunt·Σ_{n∈v} y_n.
#[derive(Debug, Clone, Default)]
pub struct Extra {
    /// Per unknown: a conductance to ground (empty: none).
    pub diag: Vec<f64>,
    /// Per unknown: a current injected (with `diag`).
    pub rhs: Vec<f64>,
    /// Conductance from every node to ground (gmin stepping).
    pub shunt: f64,
    /// Rounding floor of the relative KCL test, as a multiple of the two
    /// terms of the capacitor current (set to ~1e-15/reltol by integrators:
    /// C·x/h and C·history/h cancel to rounding when h is small).
    pub floor_ratio: f64,
}

impl Extra {
    /// Whether nothing is added.
    pub fn is_empty(&self) -> bool {
        self.diag.is_empty() && self.shunt == 0.0
    }
}

/// The iterate: unknowns and each edge's evaluation tension.
#[derive(Debug, Clone)]
pub struct State {
    /// The unknowns (node-group potentials).
    pub x: Vec<f64>,
    /// Per edge: the tension it is evaluated at (its node tension for
    /// voltage-controlled edges).
    pub vhat: Vec<f64>,
}

/// Scratch buffers reused across iterations and solves.
pub struct Work {
    /// Node potentials of the last evaluation.
    pub y: Vec<f64>,
    /// Edge node tensions.
    pub v: Vec<f64>,
    /// Edge currents.
    pub i: Vec<f64>,
    /// Edge slopes (finite: capped near zero tension).
    pub g: Vec<f64>,
    /// KCL residual per unknown.
    pub r: Vec<f64>,
    /// Scale of each residual's relative test (SPICE's current sum).
    pub scale: Vec<f64>,
    /// The rounding error of each residual ([`System::rounding_floor`]).
    pub floor: Vec<f64>,
    /// The last Newton step.
    pub dx: Vec<f64>,
    /// Jacobian values in the pattern of `System::pattern`.
    pub values: Vec<f64>,
    /// Trial unknowns and potentials of the line searches.
    xt: Vec<f64>,
    yt: Vec<f64>,
    /// Trial node tensions, evaluation tensions, currents, residual, scale.
    tv: Vec<f64>,
    tvh: Vec<f64>,
    ti: Vec<f64>,
    rt: Vec<f64>,
    st: Vec<f64>,
    /// Current, slope and evaluation tension of each edge at the previous
    /// evaluation (SPICE's device-current test).
    iprev: Vec<f64>,
    gprev: Vec<f64>,
    vprev: Vec<f64>,
    /// Edges the last device-current test left unsettled, with the unknown
    /// at their less busy end.
    unsettled: Vec<(usize, Option<usize>)>,
    /// The edges at each unknown (`System::var_edges`), built on first use.
    adj: Option<(Vec<u32>, Vec<u32>)>,
    /// The linear solver; it knows whether it holds a factorisation
    /// ([`Work::is_factored`]).
    pub lin: LinSolver,
    /// The operating point's progress observer, told at every iteration
    /// (`crate::op::Dc::observe`; `None`: no cost but the test).
    pub(crate) watch: Option<crate::op::progress::Watch>,
}

impl Work {
    /// Buffers sized for `sys`, around the linear solver `lin`.
    pub fn new(sys: &System, lin: LinSolver) -> Work {
        let (n, m, e) = (sys.nvar, sys.nnodes, sys.nedges());
        Work {
            y: vec![0.0; m],
            v: vec![0.0; e],
            i: vec![0.0; e],
            g: vec![0.0; e],
            r: vec![0.0; n],
            scale: vec![0.0; n],
            floor: vec![0.0; n],
            dx: vec![0.0; n],
            values: vec![0.0; sys.pattern.nnz()],
            xt: vec![0.0; n],
            yt: vec![0.0; m],
            tv: vec![0.0; e],
            tvh: vec![0.0; e],
            ti: vec![0.0; e],
            rt: vec![0.0; n],
            st: vec![0.0; n],
            iprev: vec![0.0; e],
            gprev: vec![0.0; e],
            vprev: vec![0.0; e],
            unsettled: Vec::new(),
            adj: None,
            lin,
            watch: None,
        }
    }

    /// Whether `lin` holds a factorisation of the current Jacobian, which
    /// chord steps and tangent solves may reuse. True after a successful
    /// [`factor`] until [`Work::mark_unfactored`] or a failed one.
    pub fn is_factored(&self) -> bool {
        self.lin.is_factored()
    }

    /// Forgets the factorisation: the next Newton run factors before it
    /// solves. Call after changing what the Jacobian was taken at (the
    /// state, a swept parameter) outside a Newton run.
    pub fn mark_unfactored(&mut self) {
        self.lin.mark_unfactored();
    }
}

/// Outcome of one Newton run.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Report {
    /// Whether every convergence test passed.
    pub converged: bool,
    /// Newton steps taken.
    pub iterations: usize,
    /// Factorisations of the Jacobian.
    pub factorizations: usize,
    /// max |KCL residual| over unknowns (A).
    pub residual_abs: f64,
    /// max |KCL residual| / Σ|currents| at that unknown.
    pub residual_rel: f64,
    /// max |v − ψ⁻¹(i)| over current-controlled edges (V).
    pub mismatch: f64,
    /// The unknown with the largest scaled residual.
    pub worst_var: Option<usize>,
    /// The edge with the largest scaled mismatch.
    pub worst_edge: Option<usize>,
    /// Set when a linear solve failed.
    pub linear_error: Option<String>,
    /// Set when an edge function gave a value that is not finite.
    pub nonfinite_edge: Option<(usize, f64)>,
}
