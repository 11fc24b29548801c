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

use crate::linsys::{LinError, LinSolver};
use crate::system::System;
use sncircuit_model::family::power::Power;
use sncircuit_model::{Circuit, EdgeFn, Options};

/// Tolerances with SPICE meanings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Tol {
    pub reltol: f64,
    pub abstol: f64,
    pub vntol: f64,
    pub gmin: f64,
    pub itl: usize,
}

impl Tol {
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

/// The circuit's edge functions with their treatment.
#[derive(Debug, Clone)]
pub struct Edges {
    pub funcs: Vec<EdgeFn>,
    /// Current-controlled treatment (unbounded slope and an inverse).
    pub cc: Vec<bool>,
    /// Whether every edge is monotone (cocontent Newton applies).
    pub all_monotone: bool,
    /// Per edge: monotone (nodal relaxation applies at its ends).
    monotone: Vec<bool>,
    /// Tension below which unbounded slopes are capped.
    pub vfloor: f64,
    /// A typical conductance (for regularisation scales).
    pub g_ref: f64,
    /// Per edge: (w, α) of a power law, else NaN (evaluated through `funcs`).
    power: Vec<(f64, f64)>,
    /// Per edge: the slope is unbounded somewhere (capped near vfloor).
    singular: Vec<bool>,
}

impl Edges {
    pub fn new(c: &Circuit, tol: &Tol) -> Edges {
        let funcs: Vec<EdgeFn> = c.edges.iter().map(|e| e.func.clone()).collect();
        let cc: Vec<bool> = funcs
            .iter()
            .map(|f| !f.traits().singular_slope.is_empty() && f.inverse(f.eval(1.0)).is_some())
            .collect();
        let all_monotone = funcs.iter().all(|f| f.traits().monotone);
        let mut slopes: Vec<f64> = funcs
            .iter()
            .map(|f| {
                let (y, _) = f.eval_slope(1.0);
                y.abs()
            })
            .filter(|s| s.is_finite() && *s > 0.0)
            .collect();
        slopes.sort_by(f64::total_cmp);
        let g_ref = slopes.get(slopes.len() / 2).copied().unwrap_or(1.0);
        Edges {
            cc,
            all_monotone,
            monotone: funcs.iter().map(|f| f.traits().monotone).collect(),
            // 10⁻⁶·vntol: small enough that the capped slope does not slow
            // Newton on edges whose tension settles near 10⁻¹² V (a cap at
            // 10⁻³·vntol cost 2× the iterations on 3·10⁴-node sweeps), large
            // enough to keep the Jacobian's conductances within ~10¹⁰ of
            // each other for α ≥ 0.2.
            vfloor: (1e-6 * tol.vntol).max(1e-300),
            g_ref,
            power: funcs
                .iter()
                .map(|f| f.power_law().unwrap_or((f64::NAN, f64::NAN)))
                .collect(),
            singular: funcs
                .iter()
                .map(|f| !f.traits().singular_slope.is_empty())
                .collect(),
            funcs,
        }
    }

    /// At DC, an edge whose two ends are held at a fixed difference by
    /// voltage sources (an edge in parallel with a source, such as an
    /// attacker edge between an Algorithm 1 sweep's terminals) contributes a
    /// constant to KCL and a constant to the total cocontent: it does not
    /// spoil the uniqueness of the operating point nor the convexity the
    /// cocontent Newton iteration relies on. Counts such edges as monotone.
    pub fn fixed_tension_is_monotone(&mut self, sys: &System) {
        for k in 0..self.monotone.len() {
            let (a, b) = sys.edge_vars(k);
            if a == b {
                self.monotone[k] = true;
            }
        }
        self.all_monotone = self.monotone.iter().all(|m| *m);
    }

    /// (ψ(v), ψ'(v)) of edge k.
    #[inline]
    fn eval_slope(&self, k: usize, v: f64) -> (f64, f64) {
        let (w, a) = self.power[k];
        if a.is_nan() {
            self.funcs[k].eval_slope(v)
        } else {
            Power::kernel_eval_slope(w, a, v)
        }
    }

    /// ψ(v) of edge k.
    #[inline]
    pub fn value(&self, k: usize, v: f64) -> f64 {
        let (w, a) = self.power[k];
        if a.is_nan() {
            self.funcs[k].eval(v)
        } else {
            Power::kernel_eval(w, a, v)
        }
    }

    /// ψ⁻¹(i) of edge k, where it exists.
    #[inline]
    pub fn inverse(&self, k: usize, i: f64) -> Option<f64> {
        let (w, a) = self.power[k];
        if a.is_nan() {
            self.funcs[k].inverse(i)
        } else {
            Power::kernel_inverse(w, a, i)
        }
    }

    /// The cocontent G(v) of edge k.
    #[inline]
    pub fn cocontent(&self, k: usize, v: f64) -> f64 {
        let (w, a) = self.power[k];
        if a.is_nan() {
            self.funcs[k].cocontent(v)
        } else {
            Power::kernel_cocontent(w, a, v)
        }
    }

    /// Current and a finite slope at tension v: unbounded slopes are replaced
    /// by the slope at ±vfloor when |v| < vfloor.
    #[inline]
    pub fn eval(&self, k: usize, v: f64) -> (f64, f64) {
        let (i, g) = self.eval_slope(k, v);
        if g.is_finite() && (v.abs() >= self.vfloor || !self.singular[k]) {
            return (i, g);
        }
        let s = if v < 0.0 { -self.vfloor } else { self.vfloor };
        let (_, gc) = self.eval_slope(k, s);
        (i, if gc.is_finite() { gc } else { 0.0 })
    }
}

/// Terms added to the nodal equations by homotopies and integrators:
/// residual_v += diag_v·x_v − rhs_v + shunt·Σ_{n∈v} y_n.
#[derive(Debug, Clone, Default)]
pub struct Extra {
    pub diag: Vec<f64>,
    pub rhs: Vec<f64>,
    /// Conductance from every node to ground (gmin stepping).
    pub shunt: f64,
    /// Rounding floor of the relative KCL test, as a multiple of the two
    /// terms of the capacitor current (set to ~1e-15/reltol by integrators:
    /// C·x/h and C·history/h cancel to rounding when h is small).
    pub floor_ratio: f64,
}

impl Extra {
    pub fn is_empty(&self) -> bool {
        self.diag.is_empty() && self.shunt == 0.0
    }
}

/// The iterate: unknowns and each edge's evaluation tension.
#[derive(Debug, Clone)]
pub struct State {
    pub x: Vec<f64>,
    pub vhat: Vec<f64>,
}

/// Scratch buffers reused across iterations and solves.
pub struct Work {
    pub y: Vec<f64>,
    pub v: Vec<f64>,
    pub i: Vec<f64>,
    pub g: Vec<f64>,
    pub r: Vec<f64>,
    pub scale: Vec<f64>,
    /// The rounding error of each residual ([`System::rounding_floor`]).
    pub floor: Vec<f64>,
    pub dx: Vec<f64>,
    pub values: Vec<f64>,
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
    pub lin: LinSolver,
    /// Whether `lin` holds a factorisation of the current Jacobian.
    pub factored: bool,
}

impl Work {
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
            factored: false,
        }
    }
}

/// Outcome of one Newton run.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Report {
    pub converged: bool,
    pub iterations: usize,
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

fn add_extra(sys: &System, extra: &Extra, x: &[f64], y: &[f64], r: &mut [f64], scale: &mut [f64]) {
    if !extra.diag.is_empty() {
        for k in 0..sys.nvar {
            // The capacitor current C(x − history)/(hβ): its size, not that of
            // its two terms, sets the scale of the relative KCL test.
            let t = extra.diag[k] * x[k] - extra.rhs[k];
            r[k] += t;
            let fl = extra.floor_ratio * ((extra.diag[k] * x[k]).abs() + extra.rhs[k].abs());
            scale[k] = if sys.scale_by_sum {
                scale[k] + t.abs() + fl
            } else {
                scale[k].max(t.abs()) + fl
            };
        }
    }
    if extra.shunt != 0.0 {
        for (n, yn) in y.iter().enumerate() {
            if let Some(v) = sys.node_var[n] {
                let t = extra.shunt * yn;
                r[v as usize] += t;
                scale[v as usize] = if sys.scale_by_sum {
                    scale[v as usize] + t.abs()
                } else {
                    scale[v as usize].max(t.abs())
                };
            }
        }
    }
}

/// Evaluates every edge: VC edges at their node tension (and sets
/// v̂ = v), CC edges at v̂. Fills w.y, w.v, w.i, w.g and the residual.
/// Returns an edge whose current is not finite, if any.
pub fn evaluate(
    sys: &System,
    edges: &Edges,
    st: &mut State,
    extra: &Extra,
    w: &mut Work,
) -> Option<(usize, f64)> {
    sys.potentials(&st.x, &mut w.y);
    sys.tensions(&w.y, &mut w.v);
    let mut bad = None;
    for k in 0..w.v.len() {
        let at = if edges.cc[k] { st.vhat[k] } else { w.v[k] };
        if !edges.cc[k] {
            st.vhat[k] = at;
        }
        let (i, g) = edges.eval(k, at);
        if !i.is_finite() && bad.is_none() {
            bad = Some((k, at));
        }
        w.i[k] = i;
        w.g[k] = if g.is_finite() { g } else { 0.0 };
    }
    sys.residual(&w.i, &mut w.r, &mut w.scale);
    sys.rounding_floor(&w.i, &w.g, &edges.cc, &w.y, &mut w.floor);
    add_extra(sys, extra, &st.x, &w.y, &mut w.r, &mut w.scale);
    bad
}

/// Assembles and factors J + extra + λ·I.
pub fn factor(sys: &System, extra: &Extra, lambda: f64, w: &mut Work) -> Result<(), LinError> {
    sys.stamp(&w.g, &mut w.values);
    let p = sys.pattern.clone();
    for k in 0..sys.nvar {
        let d = p.diag_slot(k);
        let mut add = lambda;
        if !extra.diag.is_empty() {
            add += extra.diag[k];
        }
        add += extra.shunt * sys.group_size[k];
        w.values[d] += add;
    }
    w.factored = false;
    w.lin.factor(&w.values)?;
    w.factored = true;
    Ok(())
}

struct Weights {
    wr: Vec<f64>,
    tol: Tol,
}

fn weights(tol: &Tol, w: &Work) -> Weights {
    Weights {
        wr: w
            .scale
            .iter()
            .map(|s| 1.0 / (tol.abstol + tol.reltol * s))
            .collect(),
        tol: *tol,
    }
}

#[inline]
fn wm(tol: &Tol, v: f64, vh: f64) -> f64 {
    1.0 / (tol.vntol + tol.reltol * v.abs().max(vh.abs()))
}

/// Merit and the largest scaled components.
fn merit(
    tol: &Tol,
    edges: &Edges,
    wt: &Weights,
    r: &[f64],
    v: &[f64],
    vhat: &[f64],
) -> (f64, f64, usize, f64, usize) {
    let mut m = 0.0;
    let (mut worst_r, mut wr_i) = (0.0f64, 0usize);
    for (k, &rk) in r.iter().enumerate() {
        let s = rk * wt.wr[k];
        m += s * s;
        if s.abs() > worst_r {
            worst_r = s.abs();
            wr_i = k;
        }
    }
    let (mut worst_m, mut wm_i) = (0.0f64, 0usize);
    for k in 0..v.len() {
        if edges.cc[k] {
            let s = (v[k] - vhat[k]) * wm(tol, v[k], vhat[k]);
            m += s * s;
            if s.abs() > worst_m {
                worst_m = s.abs();
                wm_i = k;
            }
        }
    }
    (m, worst_r, wr_i, worst_m, wm_i)
}

fn fill_report(rep: &mut Report, tol: &Tol, edges: &Edges, w: &Work, vhat: &[f64]) {
    let wt = weights(tol, w);
    let (_, wr, wri, wmm, wmi) = merit(tol, edges, &wt, &w.r, &w.v, vhat);
    // NaN-propagating maximum (f64::max would drop a NaN residual and report
    // the state as settled).
    rep.residual_abs = w.r.iter().fold(0.0, |a: f64, b| {
        if a.is_nan() || b.is_nan() {
            f64::NAN
        } else {
            a.max(b.abs())
        }
    });
    rep.residual_rel =
        w.r.iter()
            .zip(&w.scale)
            .map(|(r, s)| {
                if *s > 0.0 {
                    r.abs() / s
                } else if *r == 0.0 {
                    0.0
                } else {
                    1.0
                }
            })
            .fold(0.0, f64::max);
    rep.mismatch = (0..w.v.len())
        .filter(|&k| edges.cc[k])
        .map(|k| (w.v[k] - vhat[k]).abs())
        .fold(0.0, f64::max);
    rep.worst_var = (!w.r.is_empty() && wr > 0.0).then_some(wri);
    rep.worst_edge = (wmm > 0.0).then_some(wmi);
}

/// Evaluates the state and returns its tolerance-weighted residual merit.
pub fn merit_at(
    sys: &System,
    edges: &Edges,
    st: &mut State,
    extra: &Extra,
    tol: &Tol,
    w: &mut Work,
) -> f64 {
    if evaluate(sys, edges, st, extra, w).is_some() {
        return f64::INFINITY;
    }
    let wt = weights(tol, w);
    let m = merit(tol, edges, &wt, &w.r, &w.v, &st.vhat).0;
    if m.is_finite() {
        m
    } else {
        f64::INFINITY
    }
}

/// Whether the current evaluation meets the residual tolerances.
fn residual_ok(tol: &Tol, edges: &Edges, w: &Work, vhat: &[f64]) -> bool {
    for (k, &r) in w.r.iter().enumerate() {
        // Written as !(≤) so that a NaN residual fails the test.
        if !(r.abs() <= tol.abstol + tol.reltol * w.scale[k] + w.floor[k]) {
            return false;
        }
    }
    for k in 0..w.v.len() {
        if edges.cc[k]
            && !((w.v[k] - vhat[k]).abs()
                <= tol.vntol + tol.reltol * w.v[k].abs().max(vhat[k].abs()))
        {
            return false;
        }
    }
    true
}

/// SPICE's device-current tests, each within `reltol·max(|i|, I_node) +
/// abstol`, where I_node is the total current at the less busy end of the
/// edge (an edge carrying a tiny current is settled when its error is
/// negligible for the KCL of its nodes):
/// - a voltage-controlled edge's current at the new iterate agrees with the
///   linearisation the step was computed from, i_prev + g_prev·(v − v_prev)
///   (SPICE's diode `convTest`);
/// - a current-controlled edge's current is an unknown of the mixed system:
///   it changed by at most the tolerance since the previous iterate
///   (SPICE's test of branch-current unknowns), or its branch equation holds
///   to first order in current terms, |ψ'(v̂)·(v − v̂)| within the tolerance.
///
/// A change no larger than what one rounding error of the edge's tension
/// would cause, |ψ(v ± δv) − ψ(v)| with δv = 8ε·(|y_a| + |y_b|) the rounding
/// error of a tension computed from node potentials, also counts as settled:
/// the potentials cannot determine the current more finely. (A power-law
/// edge with α = 0.3 and w = 3 carries 10⁻⁴ A at 10⁻¹⁴ V; in a network at a
/// few volts its current is fixed only to about 10⁻⁴ A.) Finally KCL closes
/// the test: an unsettled edge that is the only unsettled one at its less
/// busy end is fixed there, within that node's KCL tolerance (its own
/// I_node tolerance), by the settled currents of the other edges. In a
/// series chain whose tension crosses zero this is the edge at rounding-
/// level tension, whose node tension says nothing about its current, next
/// to a settled partner. Records this evaluation as the next one's
/// linearisation point.
fn currents_settled(sys: &System, edges: &Edges, tol: &Tol, vhat: &[f64], w: &mut Work) -> bool {
    let mut unsettled = std::mem::take(&mut w.unsettled);
    unsettled.clear();
    for k in 0..w.i.len() {
        let cc = edges.cc[k];
        let at = if cc { vhat[k] } else { w.v[k] };
        let a = w.i[k];
        // A current-controlled edge's current is an unknown of the mixed
        // system (SPICE's test for branch currents: the change since the
        // previous iterate); a voltage-controlled one is tested against its
        // linearisation.
        let b = if cc {
            w.iprev[k]
        } else {
            w.iprev[k] + w.gprev[k] * (at - w.vprev[k])
        };
        w.iprev[k] = a;
        w.gprev[k] = w.g[k];
        w.vprev[k] = at;
        let (va, vb) = sys.edge_vars(k);
        let (node, end) = match (va, vb) {
            (Some(x), Some(y)) if w.scale[y] < w.scale[x] => (w.scale[y], Some(y)),
            (Some(x), Some(_)) | (Some(x), None) | (None, Some(x)) => (w.scale[x], Some(x)),
            (None, None) => (0.0, None),
        };
        let d = (a - b).abs();
        let itol = tol.reltol * node.max(a.abs()).max(b.abs()) + tol.abstol;
        if d <= itol || cc && (w.g[k] * (w.v[k] - at)).abs() <= itol {
            continue;
        }
        let dv = rounding(sys, &w.y, k);
        let res = (edges.value(k, at + dv) - a)
            .abs()
            .max((edges.value(k, at - dv) - a).abs());
        if d <= res {
            continue;
        }
        unsettled.push((k, end));
    }
    if !unsettled.is_empty() {
        // Unsettled edges per variable (both ends count).
        let mut count = std::collections::HashMap::new();
        for &(k, _) in &unsettled {
            let (va, vb) = sys.edge_vars(k);
            for v in [va, vb].into_iter().flatten() {
                *count.entry(v).or_insert(0usize) += 1;
            }
        }
        unsettled.retain(|&(k, end)| {
            let keep = end.is_none_or(|v| count[&v] > 1);
            if keep {
                log::debug!(
                    "  unsettled edge {k}: cc {} i {:e} v̂ {:e} node tension {:e}",
                    edges.cc[k],
                    w.i[k],
                    vhat[k],
                    w.v[k]
                );
            }
            keep
        });
    }
    let ok = unsettled.is_empty();
    w.unsettled = unsettled;
    ok
}

/// Scalar solves `relax` may spend per unsettled unknown before it gives up.
const RELAX_BUDGET: usize = 16;
/// The largest block of unknowns joined by stiff edges `relax` moves as one.
const RELAX_BLOCK: usize = 32;

/// Local relaxation of the edges the device-current test left unsettled,
/// once the Newton step is small and the residual within tolerance: the
/// unknown at the less busy end of each such edge gets the potential that
/// zeroes its KCL with its neighbours held, every edge at it evaluated at its
/// node tension (a monotone scalar equation). Unknowns joined by stiff edges
/// (a current-controlled edge near zero tension whose slope dwarfs the rest
/// at one of its ends: Gauss–Seidel would crawl across it) are moved as a
/// block: a common shift zeroes the block's total KCL, the stiff edges' currents
/// follow from KCL down their spanning tree, and their tensions from ψ⁻¹.
/// A neighbour whose KCL the moves push past half its tolerance is relaxed
/// in turn. This is exact where the Newton linearisation is poor (a series
/// chain whose tension crosses zero, or a current-controlled edge that
/// Newton brings down at rate 1 − α) and costs O(degree) per unknown, no
/// factorisation. Returns whether the relaxed state meets every test: no
/// unknown moved by more than `reltol·|x| + vntol`, and the residual, with
/// exact currents at the relaxed unknowns, is within tolerance everywhere.
/// Otherwise the state is restored.
fn relax(
    sys: &System,
    edges: &Edges,
    st: &mut State,
    extra: &Extra,
    tol: &Tol,
    w: &mut Work,
) -> bool {
    if w.unsettled.is_empty() || w.unsettled.iter().any(|&(_, end)| end.is_none()) {
        return false;
    }
    let adj = w.adj.take().unwrap_or_else(|| sys.var_edges());
    let save = (st.x.clone(), st.vhat.clone());
    let mut ok = Relax {
        sys,
        edges,
        tol,
        start: &adj.0,
        list: &adj.1,
        x0: &save.0,
    }
    .run(st, w);
    w.adj = Some(adj);
    // The step test, over every move (block shifts are bracketed by it; the
    // moves along a block's tree are not).
    ok = ok
        && st
            .x
            .iter()
            .zip(&save.0)
            .all(|(x, x0)| (x - x0).abs() <= tol.reltol * x0.abs() + tol.vntol);
    if ok {
        ok = evaluate(sys, edges, st, extra, w).is_none() && residual_ok(tol, edges, w, &st.vhat);
    }
    log::debug!("  relaxation: converged {ok}");
    if !ok {
        st.x = save.0;
        st.vhat = save.1;
        let _ = evaluate(sys, edges, st, extra, w);
    }
    ok
}

struct Relax<'a> {
    sys: &'a System,
    edges: &'a Edges,
    tol: &'a Tol,
    start: &'a [u32],
    list: &'a [u32],
    /// The unknowns before relaxation (the step test's origin).
    x0: &'a [f64],
}

impl Relax<'_> {
    fn inc(&self, v: usize) -> &[u32] {
        &self.list[self.start[v] as usize..self.start[v + 1] as usize]
    }

    /// +1 when unknown v is edge e's a-end (its current leaves v), else −1.
    fn sign(&self, e: usize, v: usize) -> f64 {
        if self.sys.edge_vars(e).0 == Some(v) {
            1.0
        } else {
            -1.0
        }
    }

    fn rtol(&self, w: &Work, v: usize) -> f64 {
        self.tol.abstol + self.tol.reltol * w.scale[v] + w.floor[v]
    }

    /// Sets edge e's current to i and its node tension and v̂ to v, keeping
    /// the residuals of both ends in step.
    fn set_edge(&self, st: &mut State, w: &mut Work, e: usize, v: f64, i: f64) {
        let di = i - w.i[e];
        let (a, b) = self.sys.edge_vars(e);
        if let Some(a) = a {
            w.r[a] += di;
        }
        if let Some(b) = b {
            w.r[b] -= di;
        }
        w.v[e] = v;
        w.i[e] = i;
        st.vhat[e] = v;
    }

    /// Unknown v and those joined to it by stiff edges, in BFS order with the
    /// tree edge to each one's parent; None when the block is too large or
    /// a stiff edge closes a loop in it.
    fn block(&self, w: &Work, v: usize) -> Option<Vec<(usize, Option<usize>)>> {
        let gsum = |u: usize| -> f64 { self.inc(u).iter().map(|&e| w.g[e as usize]).sum() };
        let mut out = vec![(v, None)];
        let mut head = 0;
        while head < out.len() {
            let (u, pe) = out[head];
            head += 1;
            let gu = gsum(u);
            for &e in self.inc(u) {
                let e = e as usize;
                if Some(e) == pe || !self.edges.cc[e] {
                    continue;
                }
                let (a, b) = self.sys.edge_vars(e);
                let Some(o) = (if a == Some(u) { b } else { a }) else {
                    continue;
                };
                let g = w.g[e];
                if g < STIFF * (gu - g).min(gsum(o) - g) {
                    continue;
                }
                if out.iter().any(|&(x, _)| x == o) || out.len() == RELAX_BLOCK {
                    return None;
                }
                out.push((o, Some(e)));
            }
        }
        Some(out)
    }

    fn run(&self, st: &mut State, w: &mut Work) -> bool {
        let mut queue: std::collections::VecDeque<usize> =
            w.unsettled.iter().filter_map(|&(_, end)| end).collect();
        let mut queued: std::collections::HashSet<usize> = queue.iter().copied().collect();
        let mut visited = std::collections::HashSet::new();
        let mut budget = RELAX_BUDGET * queue.len() + 64;
        while let Some(v) = queue.pop_front() {
            queued.remove(&v);
            if visited.contains(&v) && w.r[v].abs() <= 1e-3 * self.rtol(w, v) {
                continue;
            }
            if budget == 0 {
                log::debug!("  relax: budget spent at unknown {v}");
                return false;
            }
            budget -= 1;
            let Some(block) = self.block(w, v) else {
                log::debug!("  relax: no block at unknown {v}");
                return false;
            };
            if !self.relax_block(st, w, &block, &mut visited) {
                return false;
            }
            // Neighbours (and the block itself) whose KCL the moves upset.
            for &(u, _) in &block {
                for &e in self.inc(u) {
                    let (a, b) = self.sys.edge_vars(e as usize);
                    for o in [a, b].into_iter().flatten() {
                        let lim = if block.iter().any(|&(x, _)| x == o) {
                            1e-3
                        } else {
                            0.5
                        };
                        if w.r[o].abs() > lim * self.rtol(w, o) && queued.insert(o) {
                            queue.push_back(o);
                        }
                    }
                }
            }
        }
        true
    }

    fn relax_block(
        &self,
        st: &mut State,
        w: &mut Work,
        block: &[(usize, Option<usize>)],
        visited: &mut std::collections::HashSet<usize>,
    ) -> bool {
        let inb = |o: usize| block.iter().any(|&(x, _)| x == o);
        let tree = |e: usize| block.iter().any(|&(_, pe)| pe == Some(e));
        if block.iter().any(|&(u, _)| {
            self.inc(u)
                .iter()
                .any(|&e| !self.edges.monotone[e as usize])
        }) {
            return false;
        }
        // Every other edge at the block at its node tension.
        for &(u, _) in block {
            if visited.insert(u) {
                for &e in self.inc(u) {
                    let e = e as usize;
                    if !tree(e) && st.vhat[e] != w.v[e] {
                        self.set_edge(st, w, e, w.v[e], self.edges.value(e, w.v[e]));
                    }
                }
            }
        }
        let ftol = 1e-3
            * block
                .iter()
                .map(|&(u, _)| self.rtol(w, u))
                .fold(f64::INFINITY, f64::min);
        // The edges leaving the block, with the sign of their current out of
        // it: they carry the common shift.
        let bnd: Vec<(usize, f64)> = block
            .iter()
            .flat_map(|&(u, _)| self.inc(u).iter().map(move |&e| (e as usize, u)))
            .filter(|&(e, u)| {
                let (a, b) = self.sys.edge_vars(e);
                let o = if a == Some(u) { b } else { a };
                !o.is_some_and(inb)
            })
            .map(|(e, u)| (e, self.sign(e, u)))
            .collect();
        for _pass in 0..4 {
            // (1) A common shift zeroes the block's total KCL.
            let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
            for &(u, _) in block {
                let dmax = self.tol.reltol * self.x0[u].abs() + self.tol.vntol;
                let off = st.x[u] - self.x0[u];
                lo = lo.max(-dmax - off);
                hi = hi.min(dmax - off);
            }
            if !(lo < 0.0 && hi > 0.0) {
                return false;
            }
            let total: f64 = block.iter().map(|&(u, _)| w.r[u]).sum();
            let f = |d: f64| -> (f64, f64) {
                let (mut fv, mut fp) = (total, 0.0);
                for &(e, s) in &bnd {
                    let (i, g) = self.edges.eval(e, w.v[e] + s * d);
                    fv += s * (i - w.i[e]);
                    fp += g;
                }
                (fv, fp)
            };
            let Some(d) = scalar_root(f, ftol, lo, hi) else {
                log::debug!(
                    "  relax: no shift of block at unknown {} within the step tolerance",
                    block[0].0
                );
                return false;
            };
            for &(u, _) in block {
                st.x[u] += d;
            }
            for &(e, s) in &bnd {
                let nv = w.v[e] + s * d;
                self.set_edge(st, w, e, nv, self.edges.value(e, nv));
            }
            // (2) The stiff edges' currents from KCL, leaves first.
            for &(u, pe) in block.iter().rev() {
                let Some(e) = pe else { continue };
                let s = self.sign(e, u);
                let i = w.i[e] - s * w.r[u];
                let Some(vh) = self.edges.inverse(e, i).filter(|x| x.is_finite()) else {
                    return false;
                };
                let v = w.v[e];
                self.set_edge(st, w, e, v, i);
                st.vhat[e] = vh;
            }
            // (3) Potentials along the tree so that each stiff edge's node
            // tension is its ψ⁻¹(i); the other edges follow at node tension.
            for &(u, pe) in block {
                let Some(pe) = pe else { continue };
                let du = self.sign(pe, u) * (st.vhat[pe] - w.v[pe]);
                if du == 0.0 {
                    continue;
                }
                st.x[u] += du;
                for &e in self.inc(u) {
                    let e = e as usize;
                    let nv = w.v[e] + self.sign(e, u) * du;
                    if tree(e) {
                        w.v[e] = nv;
                    } else {
                        self.set_edge(st, w, e, nv, self.edges.value(e, nv));
                    }
                }
            }
            if block.iter().all(|&(u, _)| w.r[u].abs() <= ftol) {
                break;
            }
        }
        true
    }
}

/// A current-controlled edge is stiff when its slope is this many times the
/// rest at one of its ends.
const STIFF: f64 = 10.0;

/// The root of a nondecreasing f (value, slope) in [lo, hi] ∋ 0, to
/// |f| ≤ ftol: Newton from 0, safeguarded by bisection.
fn scalar_root(f: impl Fn(f64) -> (f64, f64), ftol: f64, mut lo: f64, mut hi: f64) -> Option<f64> {
    let span = hi.abs().max(lo.abs());
    if !(f(lo).0 <= 0.0 && f(hi).0 >= 0.0) {
        return None;
    }
    let mut d = 0.0;
    for _ in 0..100 {
        let (fv, fp) = f(d);
        if !fv.is_finite() {
            return None;
        }
        if fv.abs() <= ftol {
            return Some(d);
        }
        if fv < 0.0 {
            lo = d;
        } else {
            hi = d;
        }
        let n = d - fv / fp;
        d = if fp > 0.0 && n > lo && n < hi {
            n
        } else {
            0.5 * (lo + hi)
        };
        if hi - lo <= 4.0 * f64::EPSILON * d.abs().max(span) {
            return Some(d);
        }
    }
    None
}

/// Rounding error of edge k's tension computed from the potentials y.
#[inline]
fn rounding(sys: &System, y: &[f64], k: usize) -> f64 {
    let (na, nb) = sys.edge_nodes(k);
    let a = na.map(|n| y[n].abs()).unwrap_or(0.0);
    let b = nb.map(|n| y[n].abs()).unwrap_or(0.0);
    8.0 * f64::EPSILON * (a + b)
}

/// Options of one hybrid Newton run.
#[derive(Debug, Clone, Copy)]
pub struct HybridOpts {
    pub max_iter: usize,
    /// Reuse the factorisation while the iteration contracts fast (chord steps).
    pub reuse: bool,
    /// Require at least one full step before declaring convergence.
    pub min_iter: usize,
    /// Apply SPICE's device-current test (DC). Transients judge convergence
    /// on potentials and the residual of the discretised equations instead:
    /// at consensus, power-law currents are set by rounding in the tensions.
    pub current_test: bool,
}

/// DC Newton runs stop when the KCL residual is below this fraction of the
/// acceptance tolerance reltol·max|i| + abstol ([`crate::verify`]).
/// SPICE over-solves by taking at least two full Newton iterations per
/// point, so its last iterate is typically far inside the tolerance; the
/// cheap paths here (a sweep's predictor within tolerance, chord steps,
/// local relaxation) land just inside it instead. Measured with
/// `python3 bench/accuracy.py` (the section V sweep at SPICE's default
/// tolerances, worst relative error against the closed form) and the
/// 201-point sweep of the 10⁴-node power-law network of `bench/run.py`
/// (error against a reltol 10⁻¹⁰ reference, factorisations per point):
///
/// | margin | section V | ngspice | 10⁴ error | 10⁴ factorisations |
/// |---|---|---|---|---|
/// | 1   | 5.1e-4 | 2.7e-4 | 1.8e-7 | 1.65 |
/// | 0.3 | 1.6e-4 |        | 3.4e-9 | 1.84 |
/// | 0.1 | 1.1e-4 |        | 9.0e-10 | 2.01 |
pub const DC_RESIDUAL_MARGIN: f64 = 0.3;

/// Hybrid Newton from `st`. On return `st` and `w` hold the last iterate
/// and its evaluation.
pub fn hybrid(
    sys: &System,
    edges: &Edges,
    st: &mut State,
    extra: &Extra,
    tol: &Tol,
    opts: HybridOpts,
    w: &mut Work,
) -> Report {
    let mut rep = Report::default();
    let f0 = w.lin.stats.factorizations;
    let mut lambda = tol.gmin.max(1e-300);
    let mut prev_norm = f64::INFINITY;
    // With CG a chord step costs as much as a Newton step (the solve
    // dominates and the preconditioner is cheap to rebuild): never reuse.
    let reuse = opts.reuse && w.lin.reuse_pays();
    let mut use_old_factor = reuse && w.factored;
    let mut last_step_small = opts.min_iter == 0;
    // At DC the residual is driven below DC_RESIDUAL_MARGIN times the
    // acceptance tolerance (see the constant).
    let rtol = if opts.current_test {
        Tol {
            reltol: tol.reltol * DC_RESIDUAL_MARGIN,
            abstol: tol.abstol * DC_RESIDUAL_MARGIN,
            ..*tol
        }
    } else {
        *tol
    };
    for iter in 0..=opts.max_iter {
        if let Some(b) = evaluate(sys, edges, st, extra, w) {
            rep.nonfinite_edge = Some(b);
            break;
        }
        let settled = !opts.current_test
            || currents_settled(sys, edges, tol, &st.vhat, w)
            || iter == 0 && opts.min_iter == 0;
        log::debug!(
            "  conv: step_small {last_step_small} settled {settled} residual_ok {}",
            residual_ok(tol, edges, w, &st.vhat)
        );
        if last_step_small
            && iter >= opts.min_iter
            && residual_ok(&rtol, edges, w, &st.vhat)
            && (settled || extra.is_empty() && relax(sys, edges, st, extra, &rtol, w))
        {
            rep.converged = true;
            break;
        }
        if iter == opts.max_iter {
            break;
        }
        rep.iterations += 1;
        let wt = weights(tol, w);
        let (m0, wr, wri, wmm, wmi) = merit(tol, edges, &wt, &w.r, &w.v, &st.vhat);
        log::debug!("hybrid it {iter}: merit {m0:.3e} worst r {wr:.2e}@{wri} worst m {wmm:.2e}@{wmi} x={:?} vhat={:?} v={:?}", &st.x[..st.x.len().min(4)], &st.vhat[..st.vhat.len().min(4)], &w.v[..w.v.len().min(4)]);
        // Right-hand side: −(r + Σ_cc g·(v − v̂)) in edge-incidence form.
        let mut accepted = false;
        for attempt in 0..6 {
            if !(use_old_factor && attempt == 0) {
                if let Err(e) = factor(sys, extra, lambda, w) {
                    rep.linear_error = Some(e.to_string());
                    lambda = (lambda * 1e4).max(1e-9 * edges.g_ref);
                    continue;
                }
            }
            for k in 0..sys.nvar {
                w.dx[k] = -w.r[k];
            }
            for k in 0..w.v.len() {
                if edges.cc[k] {
                    let d = w.g[k] * (w.v[k] - st.vhat[k]);
                    if d != 0.0 {
                        cc_rhs(sys, k, d, &mut w.dx);
                    }
                }
            }
            if let Err(e) = w.lin.solve(&mut w.dx) {
                rep.linear_error = Some(e.to_string());
                lambda = (lambda * 1e4).max(1e-9 * edges.g_ref);
                use_old_factor = false;
                continue;
            }
            // Backtracking line search on the weighted residual. A chord
            // step (old factorisation) gets only the full step: when it does
            // not decrease the merit, a fresh Jacobian is cheaper than a
            // search along a direction that is often not a descent direction.
            let chord = use_old_factor && attempt == 0;
            let tiny = 1e-6 * (w.r.len() + w.v.len()) as f64;
            let mut t = 1.0;
            let mut best: Option<(f64, f64)> = None;
            let mut found = false;
            for _ in 0..if chord { 1 } else { 12 } {
                let m = trial(sys, edges, st, extra, &wt, t, w);
                log::debug!("   t={t:e} merit {m:.3e}");
                if m.is_finite() && (m <= (1.0 - 1e-4 * t) * m0 || m <= tiny) {
                    found = true;
                    break;
                }
                if m.is_finite() && best.is_none_or(|(_, bm)| m < bm) {
                    best = Some((t, m));
                }
                t *= 0.5;
            }
            if !found && !chord {
                if let Some((bt, bm)) = best {
                    if bm < m0 {
                        t = bt;
                        let _ = trial(sys, edges, st, extra, &wt, t, w);
                        found = true;
                    }
                }
            }
            if found {
                commit(sys, st, w);
                let step = step_small(tol, &st.x, &w.dx, t);
                last_step_small = step.0;
                let norm = step.1;
                // Chord steps only while they contract quickly.
                use_old_factor = reuse && t == 1.0 && norm < 0.25 * prev_norm;
                prev_norm = norm;
                if t == 1.0 {
                    lambda = (lambda * 0.01).max(tol.gmin.max(1e-300));
                }
                accepted = true;
                break;
            }
            if use_old_factor {
                use_old_factor = false;
                continue;
            }
            lambda = (lambda * 1e3).max(1e-9 * edges.g_ref);
        }
        if !accepted {
            break;
        }
    }
    rep.factorizations = w.lin.stats.factorizations - f0;
    fill_report(&mut rep, tol, edges, w, &st.vhat);
    rep
}

fn cc_rhs(sys: &System, k: usize, d: f64, rhs: &mut [f64]) {
    // The linearised CC current i + g(v − v̂) + g δv adds g(v − v̂) leaving a.
    let (va, vb) = sys.edge_vars(k);
    if let Some(a) = va {
        rhs[a] -= d;
    }
    if let Some(b) = vb {
        rhs[b] += d;
    }
}

/// Evaluates the merit at x + t·dx (trial buffers of `w`).
fn trial(
    sys: &System,
    edges: &Edges,
    st: &State,
    extra: &Extra,
    wt: &Weights,
    t: f64,
    w: &mut Work,
) -> f64 {
    let tol = &wt.tol;
    for k in 0..sys.nvar {
        w.xt[k] = st.x[k] + t * w.dx[k];
    }
    sys.potentials(&w.xt, &mut w.yt);
    sys.tensions(&w.yt, &mut w.tv);
    for k in 0..w.tv.len() {
        if edges.cc[k] {
            // Newton line in the current: i + t·g·(v + δv − v̂).
            let full = w.v[k] + sys.dtension(k, &w.dx);
            let il = w.i[k] + t * w.g[k] * (full - st.vhat[k]);
            match edges.inverse(k, il) {
                Some(x) if x.is_finite() => {
                    w.tvh[k] = x;
                    w.ti[k] = il;
                }
                _ => {
                    w.tvh[k] = w.tv[k];
                    w.ti[k] = edges.value(k, w.tv[k]);
                }
            }
        } else {
            w.tvh[k] = w.tv[k];
            w.ti[k] = edges.value(k, w.tv[k]);
        }
    }
    sys.residual(&w.ti, &mut w.rt, &mut w.st);
    add_extra(sys, extra, &w.xt, &w.yt, &mut w.rt, &mut w.st);
    merit(tol, edges, wt, &w.rt, &w.tv, &w.tvh).0
}

/// Accepts the last trial point.
fn commit(sys: &System, st: &mut State, w: &Work) {
    st.x.copy_from_slice(&w.xt[..sys.nvar]);
    st.vhat.copy_from_slice(&w.tvh);
}

fn step_small(tol: &Tol, x: &[f64], dx: &[f64], t: f64) -> (bool, f64) {
    let mut small = true;
    let mut norm: f64 = 0.0;
    for k in 0..x.len() {
        let d = (t * dx[k]).abs();
        norm = norm.max(d);
        if d > tol.reltol * x[k].abs() + tol.vntol {
            small = false;
        }
    }
    (small, norm)
}

/// Cocontent Newton (monotone networks): every edge evaluated at its node
/// tension; exact line search on Φ along the Newton direction. Stops when
/// converged in the consistent sense, when progress stalls, or after
/// `max_iter`. `st.vhat` is left consistent with `st.x`.
pub fn cocontent_newton(
    sys: &System,
    edges: &Edges,
    st: &mut State,
    extra: &Extra,
    tol: &Tol,
    max_iter: usize,
    w: &mut Work,
) -> Report {
    let mut rep = Report::default();
    let f0 = w.lin.stats.factorizations;
    let consistent = Edges {
        cc: vec![false; edges.cc.len()],
        ..edges.clone()
    };
    let lambda = tol.gmin.max(1e-12 * edges.g_ref);
    let mut stall = 0;
    let mut moved_small = false;
    for it in 0..max_iter {
        if let Some(b) = evaluate(sys, &consistent, st, extra, w) {
            rep.nonfinite_edge = Some(b);
            break;
        }
        let settled = currents_settled(sys, &consistent, tol, &st.vhat, w);
        if it > 0 && moved_small && settled && residual_ok(tol, &consistent, w, &st.vhat) {
            rep.converged = true;
            break;
        }
        rep.iterations += 1;
        for g in w.g.iter_mut() {
            if *g < 0.0 {
                *g = 0.0;
            }
        }
        if let Err(e) = factor(sys, extra, lambda, w) {
            rep.linear_error = Some(e.to_string());
            break;
        }
        for k in 0..sys.nvar {
            w.dx[k] = -w.r[k];
        }
        if let Err(e) = w.lin.solve(&mut w.dx) {
            rep.linear_error = Some(e.to_string());
            break;
        }
        let d0: f64 = w.r.iter().zip(&w.dx).map(|(a, b)| a * b).sum();
        if !(d0 < 0.0) {
            break;
        }
        // φ'(t) = r(x + tΔx)·Δx is non-decreasing; find its zero in (0, tmax].
        let dphi = |t: f64, w: &mut Work| -> f64 {
            for k in 0..sys.nvar {
                w.xt[k] = st.x[k] + t * w.dx[k];
            }
            sys.potentials(&w.xt, &mut w.yt);
            sys.tensions(&w.yt, &mut w.tv);
            for k in 0..w.tv.len() {
                w.ti[k] = edges.value(k, w.tv[k]);
            }
            sys.residual(&w.ti, &mut w.rt, &mut w.st);
            add_extra(sys, extra, &w.xt, &w.yt, &mut w.rt, &mut w.st);
            let s: f64 = w.rt.iter().zip(&w.dx).map(|(a, b)| a * b).sum();
            if s.is_finite() {
                s
            } else {
                f64::INFINITY
            }
        };
        let mut lo = (0.0, d0);
        let mut t = 1.0;
        let mut hi_v = dphi(t, w);
        let mut hi = (t, hi_v);
        // Extend while still descending (the Newton step can be short for
        // saturating edges).
        let mut ext = 0;
        while hi_v < 0.0 && ext < 6 {
            lo = hi;
            t *= 2.0;
            hi_v = dphi(t, w);
            hi = (t, hi_v);
            ext += 1;
        }
        let tstar = if hi_v <= 0.0 {
            hi.0
        } else {
            // Illinois regula falsi on [lo, hi].
            let (mut a, mut fa) = lo;
            let (mut b, mut fb) = hi;
            let mut side = 0;
            for _ in 0..30 {
                let c = if fb.is_finite() && fa.is_finite() && fb != fa {
                    b - fb * (b - a) / (fb - fa)
                } else {
                    0.5 * (a + b)
                };
                let c = if c > a && c < b { c } else { 0.5 * (a + b) };
                let fc = dphi(c, w);
                if fc > 0.0 {
                    b = c;
                    fb = fc;
                    if side == -1 {
                        fa *= 0.5;
                    }
                    side = -1;
                } else {
                    a = c;
                    fa = fc;
                    if side == 1 {
                        fb *= 0.5;
                    }
                    side = 1;
                }
                if (b - a) <= 1e-3 * b || fc.abs() <= 1e-3 * d0.abs() {
                    break;
                }
            }
            if a > 0.0 {
                a
            } else {
                0.5 * b
            }
        };
        let mut moved: f64 = 0.0;
        for k in 0..sys.nvar {
            let d = tstar * w.dx[k];
            moved = moved.max(d.abs() / (tol.vntol + tol.reltol * st.x[k].abs()));
            st.x[k] += d;
        }
        moved_small = moved <= 1.0;
        if moved < 1.0 {
            stall += 1;
            if stall >= 2 {
                break;
            }
        } else {
            stall = 0;
        }
    }
    let _ = evaluate(sys, &consistent, st, extra, w);
    rep.factorizations = w.lin.stats.factorizations - f0;
    fill_report(&mut rep, tol, &consistent, w, &st.vhat);
    rep
}
