//! Certificates for DC answers of monotone networks (docs/theory.md,
//! "Certificates").
//!
//! When every edge is monotone non-decreasing, the operating point minimises
//! the total cocontent P(y) = Σ G_k(v_k) + Σ_I I·(y₊ − y₋) over the
//! potentials that satisfy the voltage sources (the paper's Lemma 2). Weak
//! duality with the contents F_k = G_k* gives, for any edge flows μ and
//! voltage-source currents j that satisfy KCL exactly,
//!
//! ```text
//!   D(μ, j) = Σ_V V·j − Σ F_k(μ_k)  ≤  P*  ≤  P(y),
//!   P(y) − D(μ, j) = Σ_k [G_k(v_k) + F_k(μ_k) − v_k·μ_k]      (Tellegen)
//! ```
//!
//! and each bracket (a Fenchel–Young gap) is ≥ 0 and computable without
//! cancellation. The certificate is computed from the solver's potentials
//! alone — nothing of the solver is trusted: the potentials are made exactly
//! feasible (a group of nodes joined by voltage sources is its root's float
//! plus the exact source offsets), flows are ψ(v) on the edges off a spanning
//! forest and exactly what KCL demands on the forest (enclosed in intervals),
//! and every sum is evaluated in outward-rounded interval arithmetic.
//!
//! For a sweep source σ (Algorithm 1) the equivalent cocontent
//! Ḡ(ζ) = min P is convex with subgradient μ̄ = j_σ, so for any h > 0 and any
//! direction t of potentials with t₊ − t₋ = 1 across σ (0 across the others):
//!
//! ```text
//!   μ̄* ≤ j_σ + Σ_k FY_k(v_k + h·d_k, μ_k)/h,   μ̄* ≥ j_σ − Σ_k FY_k(v_k − h·d_k, μ_k)/h
//! ```
//!
//! with d = Eᵀt. The width is ≈ 2·gap/h + h·Ḡ'' (Ḡ'' = Σ ψ'_k d_k² for the
//! exact tangent), smallest at h = √(2·gap/Ḡ'').

mod gap;

use gap::{sum_upper, Kernel};
use sncircuit_model::family::interval::Iv;
use sncircuit_model::family::{EdgeFunction, Family};
use sncircuit_model::graph::{bfs_forest, Forest, UnionFind};
use sncircuit_model::{Circuit, Term};

/// Why a network (or a state) has no certificate.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct NoCertificate {
    /// The edge that prevents it, when one does.
    pub edge: Option<String>,
    pub reason: String,
}

impl std::fmt::Display for NoCertificate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.edge {
            Some(e) => write!(f, "edge `{e}` {}", self.reason),
            None => write!(f, "{}", self.reason),
        }
    }
}

/// The certificate of an operating point.
#[derive(Debug, Clone, serde::Serialize)]
pub struct OpCertificate {
    /// Upper bound of P(y) at the (exactly feasible) computed potentials.
    pub primal: f64,
    /// Lower bound of D(μ, j) at the KCL-exact flows.
    pub dual: f64,
    /// Upper bound of the duality gap P(y) − D(μ, j) = Σ FY_k.
    pub gap: f64,
    /// The certified interval [lower, upper] ∋ P* (= min P): lower = the
    /// dual bound, upper = the primal bound.
    pub lower: f64,
    pub upper: f64,
    /// max |μ_k − ψ_k(v_k)| over the forest edges: how far the computed
    /// state is from KCL (A).
    pub kcl_correction: f64,
    /// Per edge, a bound on |v_k − v_k*| (V) when ψ_k' ≥ m_k > 0 everywhere
    /// (Σ m_k (v_k − v_k*)² ≤ 2·gap), else None.
    pub tension_error: Vec<Option<f64>>,
    /// Per edge, a bound on |μ_k − μ_k*| (A) for the KCL-exact flows when
    /// ψ_k' ≤ M_k everywhere (Σ (μ_k − μ_k*)²/M_k ≤ 2·gap), else None.
    pub flow_error: Vec<Option<f64>>,
    /// The KCL-exact flows used (midpoints of their enclosures).
    pub flows: Vec<f64>,
}

/// Certified bounds on the flow into a sweep source at one point.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FlowBounds {
    pub lo: f64,
    pub hi: f64,
    /// The step h used.
    pub h: f64,
    /// The duality gap at the point, estimated at the midpoints (it
    /// chooses h; the bounds do not depend on its accuracy).
    pub gap_estimate: f64,
}

/// The feasibility structure of a circuit, built once and reused.
pub struct Certifier<'c> {
    c: &'c Circuit,
    n: usize,
    /// Per node (and ground = n): its group index.
    group: Vec<usize>,
    /// Per group: its root node (n for the ground group).
    root: Vec<usize>,
    ground_group: usize,
    /// Per node: the offset terms (source, sign) from its group root.
    offsets: Vec<Vec<(usize, f64)>>,
    /// Voltage-source trees (source, child, parent, child is +) in BFS order.
    src_tree: Vec<(usize, usize, usize, bool)>,
    /// Per edge: (group of a, group of b).
    edge_groups: Vec<(usize, usize)>,
    /// Per edge: its end nodes (ground = n).
    ends: Vec<(usize, usize)>,
    /// The edges whose ends are in different groups, in index order.
    between: Vec<usize>,
    /// Per current source: its end nodes (ground = n).
    isrc_ends: Vec<(usize, usize)>,
    /// Slope bounds (m, M) per edge for the error bounds.
    slopes: Vec<(f64, f64)>,
    /// Per edge: how its Fenchel–Young gap is bounded.
    kernels: Vec<Kernel>,
    /// Per edge: its function (a flat array: the per-point passes read it
    /// without touching the circuit's edge records).
    funcs: Vec<&'c dyn EdgeFunction>,
    /// `SNCIRCUIT_CERT_DEBUG` is set: print each sweep point's data.
    debug: bool,
}

/// Buffers for the per-point work of a [`Certifier`], reused from point to
/// point so that a sweep allocates nothing per point.
#[derive(Debug, Default)]
pub struct Scratch {
    vals: Vec<f64>,
    pot: Vec<Iv>,
    v: Vec<Iv>,
    mu: Vec<Iv>,
    j: Vec<Iv>,
    at_v: Vec<(f64, f64)>,
    weight: Vec<f64>,
    order: Vec<usize>,
    uf: Vec<usize>,
    comp: Vec<usize>,
    in_tree: Vec<bool>,
    tree_start: Vec<usize>,
    tree_adj: Vec<(usize, usize)>,
    seen: Vec<bool>,
    bfs: Vec<(usize, usize)>,
    out: Vec<Iv>,
    net: Vec<Iv>,
    imb: Vec<Iv>,
    vmu: Vec<Iv>,
    dpot: Vec<Iv>,
    d: Vec<Iv>,
}

impl Scratch {
    /// Empty buffers (they grow to the circuit's size on first use).
    pub fn new() -> Scratch {
        Scratch::default()
    }
}

/// Resets `v` to `len` copies of `x`, keeping its allocation.
fn refill<T: Clone>(v: &mut Vec<T>, len: usize, x: T) {
    v.clear();
    v.resize(len, x);
}

/// Union-find root with path halving (over a reused parent array).
fn uf_find(parent: &mut [usize], mut x: usize) -> usize {
    while parent[x] != x {
        parent[x] = parent[parent[x]];
        x = parent[x];
    }
    x
}

/// Joins the sets of `keep` and `other`, `keep`'s root staying the root;
/// returns whether they were apart.
fn uf_union_keep(parent: &mut [usize], keep: usize, other: usize) -> bool {
    let (rk, ro) = (uf_find(parent, keep), uf_find(parent, other));
    if rk == ro {
        return false;
    }
    parent[ro] = rk;
    true
}

/// v + sign·h·d enclosed, for h > 0. A product of two floats is exact or
/// rounded one way, which its FMA residual tells (as in [`Iv::mul`]), so
/// each end of h·d moves outward only when its rounding went inward. The
/// sum is [`Iv::add`].
#[inline]
fn shifted(v: Iv, d: Iv, h: f64, sign: f64) -> Iv {
    if d.lo == 0.0 && d.hi == 0.0 {
        return v;
    }
    // (p, r): the rounded product and its exact residual h·x − p.
    let prod = |x: f64| {
        let p = h * x;
        (p, h.mul_add(x, -p))
    };
    let (p, r) = prod(d.lo);
    let lo = if r < 0.0 { p.next_down() } else { p };
    let (p, r) = if d.hi == d.lo { (p, r) } else { prod(d.hi) };
    let hi = if r > 0.0 { p.next_up() } else { p };
    let hd = if sign > 0.0 {
        Iv::new(lo, hi)
    } else {
        Iv::new(-hi, -lo)
    };
    v.add(hd)
}

fn node_of(t: Term, n: usize) -> usize {
    t.node().unwrap_or(n)
}

/// Global slope bounds inf ψ' and sup ψ' from the closed forms.
fn slope_bounds(f: &dyn EdgeFunction) -> (f64, f64) {
    let p: Vec<f64> = f.params().iter().map(|x| x.1).collect();
    match f.family() {
        Family::Linear => (p[0], p[0]),
        Family::Power if p[1] == 1.0 => (p[0], p[0]),
        Family::DeadZone if p[1] == 0.0 => (p[0], p[0]),
        Family::DeadZone => (0.0, p[0]),
        Family::Tanh => (0.0, p[0] / p[1]),
        _ => (0.0, f64::INFINITY),
    }
}

impl<'c> Certifier<'c> {
    /// Checks that every edge is within the theory and builds the groups.
    pub fn new(c: &'c Circuit) -> Result<Certifier<'c>, NoCertificate> {
        for e in &c.edges {
            let t = e.func.traits();
            let reason = if !t.monotone {
                Some(format!(
                    "({}, {}) is not monotone non-decreasing: the operating point is then not the minimum of a convex cocontent, so no bound follows",
                    e.func.describe(),
                    t.sign.name()
                ))
            } else if e.func.family() == Family::Expr {
                Some(format!(
                    "({}) is an expression whose monotonicity is only sampled, not established",
                    e.func.describe()
                ))
            } else if e.func.content(0.0).is_none() {
                Some(format!(
                    "({}) has no closed-form content",
                    e.func.describe()
                ))
            } else {
                None
            };
            if let Some(reason) = reason {
                return Err(NoCertificate {
                    edge: Some(e.name.clone()),
                    reason,
                });
            }
        }
        let n = c.nodes.len();
        // Union-find over voltage sources.
        let mut sets = UnionFind::new(n + 1);
        let mut ends = Vec::with_capacity(c.vsources.len());
        for src in &c.vsources {
            let (a, b) = (node_of(src.pos, n), node_of(src.neg, n));
            if !sets.union(a, b) {
                return Err(NoCertificate {
                    edge: None,
                    reason: format!("voltage source {} closes a loop of sources", src.name),
                });
            }
            ends.push((a, b));
        }
        // Groups: BFS from ground, then from each unvisited node.
        let Forest {
            tree_of: group,
            roots: root,
            path: offsets,
            edges: src_tree,
        } = bfs_forest(n + 1, &ends, std::iter::once(n).chain(0..n));
        let edge_ends: Vec<(usize, usize)> = c
            .edges
            .iter()
            .map(|e| (node_of(e.a, n), node_of(e.b, n)))
            .collect();
        let edge_groups: Vec<(usize, usize)> = edge_ends
            .iter()
            .map(|&(a, b)| (group[a], group[b]))
            .collect();
        let between = (0..edge_groups.len())
            .filter(|&k| edge_groups[k].0 != edge_groups[k].1)
            .collect();
        let isrc_ends = c
            .isources
            .iter()
            .map(|s| (node_of(s.pos, n), node_of(s.neg, n)))
            .collect();
        let slopes = c.edges.iter().map(|e| slope_bounds(&*e.func)).collect();
        let kernels = c.edges.iter().map(|e| Kernel::of(&*e.func)).collect();
        let funcs = c.edges.iter().map(|e| &*e.func).collect();
        Ok(Certifier {
            c,
            n,
            group,
            root,
            ground_group: 0,
            offsets,
            src_tree,
            edge_groups,
            ends: edge_ends,
            between,
            isrc_ends,
            slopes,
            kernels,
            funcs,
            debug: std::env::var_os("SNCIRCUIT_CERT_DEBUG").is_some(),
        })
    }

    /// Edge k joins two different groups.
    fn is_between(&self, k: usize) -> bool {
        let (a, b) = self.edge_groups[k];
        a != b
    }

    /// The exactly feasible potential of node i (ground: n) enclosed, from
    /// the float potential of its group root and the exact source offsets
    /// `vals`.
    fn potential(&self, y: &[f64], i: usize, vals: &[f64]) -> Iv {
        let g = self.group[i];
        let r = self.root[g];
        let mut p = if r == self.n {
            Iv::pt(0.0)
        } else {
            Iv::pt(y[r])
        };
        for &(s, sg) in &self.offsets[i] {
            p = p.add(Iv::pt(vals[s]).scale(sg));
        }
        p
    }

    /// The tensions of the exactly feasible potentials into `s.v`, for the
    /// source values in `s.vals`.
    fn tensions(&self, y: &[f64], s: &mut Scratch) {
        let Scratch { vals, pot, v, .. } = s;
        pot.clear();
        pot.extend((0..=self.n).map(|i| self.potential(y, i, vals)));
        v.clear();
        v.extend(self.ends.iter().map(|&(a, b)| pot[a].sub(pot[b])));
    }

    /// KCL-exact flows for the tensions in `s.v`: ψ(v) off a maximum-slope
    /// spanning forest of the groups, and on the forest what KCL forces
    /// (enclosed). Fills `s.mu` (the flows), `s.j` (the voltage-source
    /// currents) and `s.at_v` ((ψ, ψ') at the tensions' midpoints), and
    /// returns max |μ_k − ψ_k(v_k)| over the forest.
    fn exact_flows(&self, s: &mut Scratch) -> Result<f64, NoCertificate> {
        let c = self.c;
        let m = c.edges.len();
        let ng = self.root.len();
        let Scratch {
            v,
            mu,
            j,
            at_v,
            weight,
            order,
            uf,
            comp,
            in_tree,
            tree_start,
            tree_adj,
            seen,
            bfs,
            out,
            net,
            imb,
            ..
        } = s;
        mu.clear();
        at_v.clear();
        weight.clear();
        for (k, (kern, &f)) in self.kernels.iter().zip(&self.funcs).enumerate() {
            let (i, d) = kern.eval_slope(f, v[k].mid());
            if !i.is_finite() {
                return Err(NoCertificate {
                    edge: Some(c.edges[k].name.clone()),
                    reason: format!("has a current that is not finite at {:e} V", v[k].mid()),
                });
            }
            mu.push(Iv::pt(i));
            at_v.push((i, d));
            weight.push(if d.is_nan() { 0.0 } else { d });
        }
        // Kruskal, heaviest slope first: KCL corrections land where they
        // cost least (a gap of δ²/(2ψ')). The order is total (ties by
        // index), so the sorted order does not depend on where the sort
        // starts: it starts from the previous point's order, which the
        // slopes along a sweep change little, and the stable sort (which
        // merges existing runs) is then close to linear. The previous order
        // is used only if it is a permutation of this circuit's edges
        // between groups (a scratch passed from another circuit is not).
        refill(in_tree, m, false);
        let mut reuse = order.len() == self.between.len();
        if reuse {
            for &k in order.iter() {
                if k >= m || in_tree[k] || !self.is_between(k) {
                    reuse = false;
                    break;
                }
                in_tree[k] = true;
            }
            refill(in_tree, m, false);
        }
        if !reuse {
            order.clear();
            order.extend_from_slice(&self.between);
        }
        order.sort_by(|&a, &b| weight[b].total_cmp(&weight[a]).then(a.cmp(&b)));
        uf.clear();
        uf.extend(0..ng);
        // The forest's adjacency in compressed rows: degrees, then slots.
        refill(tree_start, ng + 1, 0);
        for &k in order.iter() {
            let (a, b) = self.edge_groups[k];
            // Keep the ground group a root; otherwise a's root stays.
            let (keep, other) = if uf_find(uf, b) == self.ground_group {
                (b, a)
            } else {
                (a, b)
            };
            if uf_union_keep(uf, keep, other) {
                in_tree[k] = true;
                tree_start[a + 1] += 1;
                tree_start[b + 1] += 1;
            }
        }
        for g in 0..ng {
            tree_start[g + 1] += tree_start[g];
        }
        refill(tree_adj, tree_start[ng], (0, 0));
        {
            // Slots filled in the order the old per-group lists were:
            // forest edges by rank, both ends.
            let fill = &mut *comp; // reused as the per-group cursor
            fill.clear();
            fill.extend_from_slice(&tree_start[..ng]);
            for &k in order.iter() {
                if in_tree[k] {
                    let (a, b) = self.edge_groups[k];
                    tree_adj[fill[a]] = (b, k);
                    fill[a] += 1;
                    tree_adj[fill[b]] = (a, k);
                    fill[b] += 1;
                }
            }
        }
        // Current-source injections per group (current leaving the group).
        refill(out, ng, Iv::pt(0.0));
        for (src, &(p, q)) in c.isources.iter().zip(&self.isrc_ends) {
            let (p, q) = (self.group[p], self.group[q]);
            out[p] = out[p].add(Iv::pt(src.value));
            out[q] = out[q].sub(Iv::pt(src.value));
        }
        // A floating component must receive no net injection, exactly.
        // (Its root's KCL equation is then implied by the others.) The net
        // injection is summed in intervals: exact sums of floats stay points.
        comp.clear();
        for g in 0..ng {
            let r = uf_find(uf, g);
            comp.push(r);
        }
        let ground_comp = comp[self.ground_group];
        refill(net, ng, Iv::pt(0.0));
        for (src, &(p, q)) in c.isources.iter().zip(&self.isrc_ends) {
            let (p, q) = (self.group[p], self.group[q]);
            if comp[p] != comp[q] {
                net[comp[p]] = net[comp[p]].sub(Iv::pt(src.value));
                net[comp[q]] = net[comp[q]].add(Iv::pt(src.value));
            }
        }
        for (g, x) in net.iter().enumerate() {
            if g != ground_comp && *x != Iv::pt(0.0) {
                let node = self.root[g];
                return Err(NoCertificate {
                    edge: None,
                    reason: format!(
                        "the current sources into the component of node {} (no DC path to ground) do not sum to exactly 0 A",
                        self.c.nodes.get(node).map(|n| n.name.as_str()).unwrap_or("0")
                    ),
                });
            }
        }
        // BFS over the forest from each root, then leaves first.
        refill(seen, ng, false);
        bfs.clear(); // (group, parent edge)
        for r in std::iter::once(self.ground_group).chain(0..ng) {
            if seen[r] {
                continue;
            }
            seen[r] = true;
            bfs.push((r, usize::MAX));
            let mut head = bfs.len() - 1;
            while head < bfs.len() {
                let (u, _) = bfs[head];
                head += 1;
                for &(w, k) in &tree_adj[tree_start[u]..tree_start[u + 1]] {
                    if !seen[w] {
                        seen[w] = true;
                        bfs.push((w, k));
                    }
                }
            }
        }
        // Net current leaving each group through non-forest edges + sources.
        for k in 0..m {
            if in_tree[k] {
                continue;
            }
            let (a, b) = self.edge_groups[k];
            if a != b {
                out[a] = out[a].add(mu[k]);
                out[b] = out[b].sub(mu[k]);
            }
        }
        let mut correction = 0.0f64;
        for &(g, k) in bfs.iter().rev() {
            if k == usize::MAX {
                continue;
            }
            let (a, b) = self.edge_groups[k];
            // KCL at g: out[g] ± μ_k = 0.
            let new = if a == g { out[g].neg() } else { out[g] };
            correction = correction.max((new.mid() - mu[k].mid()).abs());
            mu[k] = new;
            out[a] = out[a].add(new);
            out[b] = out[b].sub(new);
        }
        // Voltage-source currents from the node imbalances.
        refill(imb, self.n + 1, Iv::pt(0.0));
        for (k, &(a, b)) in self.ends.iter().enumerate() {
            imb[a] = imb[a].add(mu[k]);
            imb[b] = imb[b].sub(mu[k]);
        }
        for (src, &(a, b)) in c.isources.iter().zip(&self.isrc_ends) {
            imb[a] = imb[a].add(Iv::pt(src.value));
            imb[b] = imb[b].sub(Iv::pt(src.value));
        }
        refill(j, c.vsources.len(), Iv::pt(0.0));
        for &(src, child, par, child_is_pos) in self.src_tree.iter().rev() {
            let need = imb[child];
            j[src] = if child_is_pos { need } else { need.neg() };
            imb[par] = imb[par].add(need);
        }
        Ok(correction)
    }

    /// Fills `s.vmu` with each edge kernel's per-point data for the flows
    /// in `s.mu`.
    fn prepare(&self, s: &mut Scratch) {
        let Scratch { mu, vmu, .. } = s;
        vmu.clear();
        vmu.extend(
            self.kernels
                .iter()
                .zip(mu.iter())
                .map(|(k, &m)| k.prepare(m)),
        );
    }

    /// Upper bound of Σ FY_k over the boxes v_k × μ_k, summed in floats
    /// with the a-priori bound of the sum's rounding ([`gap::sum_upper`]).
    fn gap_upper(&self, s: &Scratch) -> f64 {
        let m = self.kernels.len();
        let (v, mu, vmu) = (&s.v[..m], &s.mu[..m], &s.vmu[..m]);
        let mut acc = 0.0f64;
        for k in 0..m {
            acc += self.kernels[k].gap_upper(self.funcs[k], v[k], mu[k], vmu[k]);
        }
        sum_upper(acc, m)
    }

    /// Upper bounds of Σ FY_k over the boxes (v_k + h·d_k) × μ_k and
    /// (v_k − h·d_k) × μ_k (h > 0), in one pass, as [`Certifier::gap_upper`].
    fn gap_upper_pm(&self, s: &Scratch, h: f64) -> (f64, f64) {
        let m = self.kernels.len();
        let (v, d, mu, vmu) = (&s.v[..m], &s.d[..m], &s.mu[..m], &s.vmu[..m]);
        let (mut plus, mut minus) = (0.0f64, 0.0f64);
        for k in 0..m {
            let (kern, f) = (&self.kernels[k], self.funcs[k]);
            let vp = shifted(v[k], d[k], h, 1.0);
            let vm = shifted(v[k], d[k], h, -1.0);
            plus += kern.gap_upper(f, vp, mu[k], vmu[k]);
            minus += kern.gap_upper(f, vm, mu[k], vmu[k]);
        }
        (sum_upper(plus, m), sum_upper(minus, m))
    }

    /// The certificate of an operating point with node potentials `y`.
    pub fn op(&self, y: &[f64]) -> Result<OpCertificate, NoCertificate> {
        let c = self.c;
        let mut s = Scratch::new();
        s.vals.extend(c.vsources.iter().map(|src| src.value));
        self.tensions(y, &mut s);
        let correction = self.exact_flows(&mut s)?;
        self.prepare(&mut s);
        let g = self.gap_upper(&s);
        let (v, mu, j, vals) = (&s.v, &s.mu, &s.j, &s.vals);
        // P(y): G is convex, so its maximum over v's box is at an end.
        let mut p = Iv::pt(0.0);
        for (k, e) in c.edges.iter().enumerate() {
            let g1 = e.func.cocontent_iv(v[k].lo).expect("checked");
            let g2 = e.func.cocontent_iv(v[k].hi).expect("checked");
            p = p.add(Iv::new(g1.lo.min(g2.lo), g1.hi.max(g2.hi)));
        }
        for src in &c.isources {
            let a = self.potential(y, node_of(src.pos, self.n), vals);
            let b = self.potential(y, node_of(src.neg, self.n), vals);
            p = p.add(a.sub(b).scale(src.value));
        }
        // D(μ, j): F is convex, so its maximum over μ's box is at an end.
        let mut d = Iv::pt(0.0);
        for (k, js) in j.iter().enumerate() {
            d = d.add(js.scale(c.vsources[k].value));
        }
        for (k, e) in c.edges.iter().enumerate() {
            let f1 = e.func.content_iv(mu[k].lo).expect("checked");
            let f2 = e.func.content_iv(mu[k].hi).expect("checked");
            d = d.sub(Iv::new(f1.lo.min(f2.lo), f1.hi.max(f2.hi)));
        }
        let tension_error = self
            .slopes
            .iter()
            .map(|&(lo, _)| (lo > 0.0).then(|| (2.0 * g / lo).sqrt() * (1.0 + 1e-12)))
            .collect();
        let flow_error = self
            .slopes
            .iter()
            .zip(mu)
            .map(|(&(_, hi), m)| {
                hi.is_finite()
                    .then(|| (2.0 * g * hi).sqrt() * (1.0 + 1e-12) + 0.5 * m.width())
            })
            .collect();
        Ok(OpCertificate {
            primal: p.sup(),
            dual: d.inf(),
            gap: g,
            lower: d.inf(),
            upper: p.sup(),
            kcl_correction: correction,
            tension_error,
            flow_error,
            flows: mu.iter().map(|m| m.mid()).collect(),
        })
    }

    /// Certified bounds on the current delivered by voltage source `sweep`
    /// (its + terminal into the network) when its value is `value`, at
    /// potentials `y`, with `t` the
    /// derivative of the potentials with respect to that source's value
    /// (any approximation: only the width depends on it).
    pub fn sweep_point(
        &self,
        sweep: usize,
        value: f64,
        y: &[f64],
        t: &[f64],
    ) -> Result<FlowBounds, NoCertificate> {
        self.sweep_point_with(&mut Scratch::new(), sweep, value, y, t)
    }

    /// [`Certifier::sweep_point`] with caller-owned buffers: a sweep passes
    /// the same [`Scratch`] for every point.
    pub fn sweep_point_with(
        &self,
        s: &mut Scratch,
        sweep: usize,
        value: f64,
        y: &[f64],
        t: &[f64],
    ) -> Result<FlowBounds, NoCertificate> {
        let c = self.c;
        s.vals.clear();
        s.vals.extend(c.vsources.iter().map(|src| src.value));
        s.vals[sweep] = value;
        self.tensions(y, s);
        self.exact_flows(s)?;
        self.prepare(s);
        let jb = s.j[sweep];
        // d = Eᵀt with t exactly feasible: the group roots move by t(root),
        // the nodes offset by the sweep source by ±1 on top.
        s.dpot.clear();
        s.dpot.extend((0..=self.n).map(|i| {
            let r = self.root[self.group[i]];
            let mut p = if r == self.n {
                Iv::pt(0.0)
            } else {
                Iv::pt(t[r])
            };
            for &(src, sg) in &self.offsets[i] {
                if src == sweep {
                    p = p.add(Iv::pt(sg));
                }
            }
            p
        }));
        {
            let Scratch { dpot, d, .. } = &mut *s;
            d.clear();
            d.extend(self.ends.iter().map(|&(a, b)| dpot[a].sub(dpot[b])));
        }
        let (v, mu, d) = (&s.v, &s.mu, &s.d);
        // The step: the gap and the curvature estimated at the midpoints,
        // the gap to second order, (μ − ψ(v))²/(2ψ'), from the values the
        // flows were built from (an edge off the forest contributes 0).
        let mut gap0 = 0.0;
        let mut curv = 0.0;
        let mut singular = false;
        let dmax = d.iter().fold(0.0f64, |a, x| a.max(x.mag()));
        for (k, &f) in self.funcs.iter().enumerate() {
            let (i, sl) = s.at_v[k];
            let dm = mu[k].mid() - i;
            if dm != 0.0 {
                gap0 += if sl > 0.0 && sl.is_finite() {
                    dm * dm / (2.0 * sl)
                } else {
                    f.fenchel_gap(v[k].mid(), mu[k].mid())
                        .map(|g| g.mid())
                        .unwrap_or(f64::INFINITY)
                };
            }
            let dk = d[k].mid();
            if dk != 0.0 {
                if sl.is_finite() {
                    curv += sl * dk * dk;
                } else {
                    // An edge at an infinite slope (a power law with α < 1 at
                    // v = 0): Ḡ is not twice differentiable there.
                    // (a direction of rounding size, from a secant of
                    // equal potentials, does not count)
                    singular |= dk.abs() > 1e-8 * dmax;
                }
            }
        }
        let scale = y.iter().fold(1.0f64, |a, b| a.max(b.abs()));
        let floor = 1e-14 * scale;
        let mut h = if curv > 0.0 && curv.is_finite() && gap0.is_finite() {
            (2.0 * gap0 / curv).sqrt()
        } else {
            1e-7 * scale
        };
        // (NaN fails the comparison and takes the floor too)
        if h.is_nan() || h < floor {
            h = floor;
        }
        // Every h gives valid bounds, so where the quadratic model of the
        // width does not hold, a few smaller steps are tried and the best
        // bound on each side is kept.
        let steps = [1.0, 1.0 / 16.0, 1.0 / 256.0, 1.0 / 4096.0];
        let steps = if singular { &steps[..] } else { &steps[..1] };
        let (mut up, mut dn, mut h_up) = (f64::INFINITY, f64::INFINITY, h);
        for &f in steps {
            let h = (h * f).max(floor);
            // Σ FY(v ± h·d, μ)/h, rounded up.
            let (p, m) = self.gap_upper_pm(s, h);
            let (u, l) = ((p / h).next_up(), (m / h).next_up());
            if u < up {
                (up, h_up) = (u, h);
            }
            dn = dn.min(l);
        }
        if self.debug {
            eprintln!("j {jb:?} gap0 {gap0:e} curv {curv:e} singular {singular} h {h:e} up {up:?} dn {dn:?}");
            for k in 0..v.len() {
                eprintln!("  edge {k}: v {:?} d {:?} mu {:?}", v[k], d[k], mu[k]);
            }
        }
        Ok(FlowBounds {
            lo: jb.sub(Iv::pt(dn)).inf(),
            hi: jb.add(Iv::pt(up)).sup(),
            h: h_up,
            gap_estimate: gap0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circuit(text: &str) -> Circuit {
        let p = sncircuit_netlist::parse_str("t.cir", text, None);
        sncircuit_model::elaborate(&p)
            .circuit
            .expect("valid netlist")
    }

    /// The paper's cocontent example, solved exactly at y = (3, 1, 0) with
    /// v3 grounded; perturbing v2 by δ leaves a certificate that still
    /// holds P* = 1.5, with the gap of second order in δ and tension bounds
    /// that cover the error.
    #[test]
    fn perturbed_points_keep_valid_bounds() {
        let c = circuit("t\nR1 v1 v2 2\nR2 v2 v3 1\nV1 v1 v3 3\nR3 v3 0 1\n.end\n");
        let k = Certifier::new(&c).unwrap();
        let (i1, i2, i3) = (
            c.node("v1").unwrap(),
            c.node("v2").unwrap(),
            c.node("v3").unwrap(),
        );
        for delta in [0.0, 1e-9, 1e-6, 1e-3, 0.3] {
            let mut y = vec![0.0; 3];
            y[i1] = 3.0;
            y[i2] = 1.0 + delta;
            y[i3] = 0.0;
            let r = k.op(&y).unwrap();
            assert!(
                r.lower <= 1.5 && 1.5 <= r.upper,
                "δ = {delta}: [{}, {}]",
                r.lower,
                r.upper
            );
            // KCL-exact flows make the gap (μ − ψ(v))²-like: for δ = 0 it is
            // rounding, for δ > 0 of order δ² (here exactly 3δ²/4 for one
            // choice of forest; allow a factor 4 either way).
            if delta > 0.0 {
                assert!(
                    r.gap >= 0.1 * delta * delta && r.gap <= 4.0 * delta * delta,
                    "δ = {delta}: gap {}",
                    r.gap
                );
                // Tension errors: re2's true tension is 1, computed 1 − δ.
                let b = r.tension_error[1].unwrap();
                assert!(b >= delta, "δ = {delta}: bound {b} below the error");
            } else {
                assert!(r.gap <= 1e-15);
            }
        }
    }

    #[test]
    fn sweep_bounds_hold_for_any_direction_and_step() {
        // Two resistors in series (1 Ω + 3 Ω): μ̄ = ζ/4 exactly. Any t with
        // t_p − t_q = 1 gives valid bounds; a poor one gives wide ones.
        let mut c = circuit("t\nR1 p m 1\nR2 m q 3\n.end\n");
        c.vsources.push(sncircuit_model::Source {
            name: "vsweep".into(),
            pos: c.term("p").unwrap(),
            neg: c.term("q").unwrap(),
            value: 0.0,
            span: Default::default(),
        });
        let k = Certifier::new(&c).unwrap();
        let (p, m) = (c.node("p").unwrap(), c.node("m").unwrap());
        let q = c.node("q").unwrap();
        let zeta = 2.0;
        let mut y = vec![0.0; 3];
        y[p] = zeta;
        y[m] = zeta * 3.0 / 4.0 + 1e-7;
        let mut widths = Vec::new();
        for tm in [0.75, 0.7, 0.0, 2.0] {
            let mut t = vec![0.0; 3];
            t[p] = 1.0;
            t[m] = tm;
            t[q] = 0.0;
            let b = k.sweep_point(0, zeta, &y, &t).unwrap();
            assert!(
                b.lo <= 0.5 && 0.5 <= b.hi,
                "t_m = {tm}: [{}, {}]",
                b.lo,
                b.hi
            );
            widths.push(b.hi - b.lo);
        }
        // The exact tangent (3/4) gives the narrowest interval.
        assert!(
            widths[0] < widths[1] && widths[0] < widths[2] && widths[0] < widths[3],
            "{widths:?}"
        );
        assert!(widths[0] < 1e-6, "{widths:?}");
    }

    /// A chain of power-law edges p = n0 – n1 – … – n6 = q with a sweep
    /// source across: μ̄ solves ζ = Σ sgn(μ)(|μ|/w_k)^{1/α_k}.
    fn chain() -> (Circuit, Vec<(f64, f64)>) {
        let edges = vec![
            (3.0, 0.4),
            (0.5, 1.7),
            (2.0, 0.5),
            (4.0, 0.2),
            (1.0, 1.0),
            (0.7, 3.0),
        ];
        let mut d = String::from("t\n");
        for (k, (w, a)) in edges.iter().enumerate() {
            d.push_str(&format!(
                ".model m{k} power(w={w} alpha={a})\nR{k} n{k} n{} m{k}\n",
                k + 1
            ));
        }
        d.push_str(".end\n");
        let mut c = circuit(&d);
        c.vsources.push(sncircuit_model::Source {
            name: "vsweep".into(),
            pos: c.term("n0").unwrap(),
            neg: c.term("n6").unwrap(),
            value: 0.0,
            span: Default::default(),
        });
        (c, edges)
    }

    /// The chain's exact flow and node potentials at ζ (bisection on μ to
    /// the last bit; the closed form is monotone in μ).
    fn chain_solution(c: &Circuit, edges: &[(f64, f64)], zeta: f64) -> (f64, Vec<f64>) {
        let drop = |mu: f64, k: usize| {
            let (w, a) = edges[k];
            mu.signum() * (mu.abs() / w).powf(1.0 / a)
        };
        let total = |mu: f64| (0..edges.len()).map(|k| drop(mu, k)).sum::<f64>();
        let (mut lo, mut hi) = (-1e6f64, 1e6f64);
        for _ in 0..2000 {
            let mid = 0.5 * (lo + hi);
            if mid == lo || mid == hi {
                break;
            }
            if total(mid) < zeta {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let mu = 0.5 * (lo + hi);
        let mut y = vec![0.0; c.nodes.len()];
        let mut pot = zeta;
        for k in 0..=edges.len() {
            y[c.node(&format!("n{k}")).unwrap()] = pot;
            if k < edges.len() {
                pot -= drop(mu, k);
            }
        }
        y[c.node("n6").unwrap()] = 0.0;
        (mu, y)
    }

    /// The forest's edge order is carried from point to point in the
    /// scratch (only the sort's speed may depend on it): with the slopes
    /// reordered from one point to the next by ζ jumping over six decades,
    /// a shared scratch gives bit for bit the bounds of a fresh one, and
    /// they contain the exact flow. A scratch carried over from another
    /// circuit is detected and rebuilt (the same bounds again).
    #[test]
    fn a_reused_scratch_gives_the_bounds_of_a_fresh_one() {
        let (c, edges) = chain();
        let k = Certifier::new(&c).unwrap();
        let mut shared = Scratch::new();
        // Another circuit (three edges between groups), to leave a foreign
        // order in the scratch.
        let mut other = circuit("t\nR1 a b 1\nR2 b c 2\nR3 c 0 3\n.end\n");
        other.vsources.push(sncircuit_model::Source {
            name: "vsweep".into(),
            pos: other.term("a").unwrap(),
            neg: other.term("0").unwrap(),
            value: 0.0,
            span: Default::default(),
        });
        let ko = Certifier::new(&other).unwrap();
        let yo = vec![0.5; other.nodes.len()];
        let to = vec![0.25; other.nodes.len()];
        for (i, zeta) in [1e-3, 1e3, -2.0, 5e2, -1e-2, 40.0, -3e2]
            .into_iter()
            .enumerate()
        {
            let (mu, mut y) = chain_solution(&c, &edges, zeta);
            // Off the solution by 1e-9 relative at the interior nodes, so
            // that the forest corrections are not zero.
            for k in 1..edges.len() {
                let j = c.node(&format!("n{k}")).unwrap();
                y[j] *= 1.0 + 1e-9 * if k % 2 == 0 { 1.0 } else { -1.0 };
            }
            // The tangent of the exact solution, by a central difference.
            let dz = 1e-6 * zeta.abs();
            let (_, yp) = chain_solution(&c, &edges, zeta + dz);
            let (_, ym) = chain_solution(&c, &edges, zeta - dz);
            let t: Vec<f64> = yp
                .iter()
                .zip(&ym)
                .map(|(a, b)| (a - b) / (2.0 * dz))
                .collect();
            if i == 4 {
                let a = ko.sweep_point_with(&mut shared, 0, 1.0, &yo, &to).unwrap();
                assert_eq!(a, ko.sweep_point(0, 1.0, &yo, &to).unwrap());
            }
            let a = k.sweep_point_with(&mut shared, 0, zeta, &y, &t).unwrap();
            let b = k.sweep_point(0, zeta, &y, &t).unwrap();
            assert_eq!(a, b, "ζ = {zeta}");
            // Slack 1e-13·|μ|: the bisection's μ is within a few ulps of
            // the exact one; the intervals are ~1e-9 relative wide.
            let slack = 1e-13 * mu.abs();
            assert!(
                a.lo - slack <= mu && mu <= a.hi + slack,
                "ζ = {zeta}: [{}, {}] misses {mu}",
                a.lo,
                a.hi
            );
            // Narrow where the perturbation is small against the tensions
            // (|ζ| ≥ 1; at ζ = 1e-3 the flows are ~1e-9 A and the interval
            // is as wide as μ itself).
            if zeta.abs() >= 1.0 {
                assert!(a.hi - a.lo <= 1e-6 * mu.abs(), "ζ = {zeta}: {a:?}");
            }
        }
    }
}
