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

use sncircuit_model::family::interval::Iv;
use sncircuit_model::family::Family;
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
    /// Slope bounds (m, M) per edge for the error bounds.
    slopes: Vec<(f64, f64)>,
}

fn node_of(t: Term, n: usize) -> usize {
    t.node().unwrap_or(n)
}

/// Global slope bounds inf ψ' and sup ψ' from the closed forms.
fn slope_bounds(f: &dyn sncircuit_model::family::EdgeFunction) -> (f64, f64) {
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
        let edge_groups = c
            .edges
            .iter()
            .map(|e| (group[node_of(e.a, n)], group[node_of(e.b, n)]))
            .collect();
        let slopes = c.edges.iter().map(|e| slope_bounds(&*e.func)).collect();
        Ok(Certifier {
            c,
            n,
            group,
            root,
            ground_group: 0,
            offsets,
            src_tree,
            edge_groups,
            slopes,
        })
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

    fn tensions(&self, y: &[f64], vals: &[f64]) -> Vec<Iv> {
        let pot: Vec<Iv> = (0..=self.n).map(|i| self.potential(y, i, vals)).collect();
        self.c
            .edges
            .iter()
            .map(|e| pot[node_of(e.a, self.n)].sub(pot[node_of(e.b, self.n)]))
            .collect()
    }

    /// KCL-exact flows: ψ(v) off a maximum-slope spanning forest of the
    /// groups, and on the forest what KCL forces (enclosed). Returns the
    /// flows and the voltage-source currents.
    #[allow(clippy::type_complexity)]
    fn exact_flows(
        &self,
        v: &[Iv],
    ) -> Result<(Vec<Iv>, Vec<Iv>, f64, Vec<(f64, f64)>), NoCertificate> {
        let c = self.c;
        let m = c.edges.len();
        let ng = self.root.len();
        let mut mu = vec![Iv::pt(0.0); m];
        let mut weight = vec![0.0f64; m];
        let mut at_v = vec![(0.0f64, 0.0f64); m];
        for (k, e) in c.edges.iter().enumerate() {
            let (i, d) = e.func.eval_slope(v[k].mid());
            if !i.is_finite() {
                return Err(NoCertificate {
                    edge: Some(e.name.clone()),
                    reason: format!("has a current that is not finite at {:e} V", v[k].mid()),
                });
            }
            mu[k] = Iv::pt(i);
            at_v[k] = (i, d);
            weight[k] = if d.is_nan() { 0.0 } else { d };
        }
        // Kruskal, heaviest slope first: KCL corrections land where they
        // cost least (a gap of δ²/(2ψ')).
        let mut order: Vec<usize> = (0..m)
            .filter(|&k| self.edge_groups[k].0 != self.edge_groups[k].1)
            .collect();
        order.sort_by(|&a, &b| weight[b].total_cmp(&weight[a]).then(a.cmp(&b)));
        let mut uf = UnionFind::new(ng);
        let mut tree_adj: Vec<Vec<(usize, usize)>> = vec![Vec::new(); ng];
        let mut in_tree = vec![false; m];
        for &k in &order {
            let (a, b) = self.edge_groups[k];
            // Keep the ground group a root; otherwise a's root stays.
            let (keep, other) = if uf.find(b) == self.ground_group {
                (b, a)
            } else {
                (a, b)
            };
            if uf.union_keep(keep, other) {
                in_tree[k] = true;
                tree_adj[a].push((b, k));
                tree_adj[b].push((a, k));
            }
        }
        // Current-source injections per group (current leaving the group).
        let mut inj = vec![Iv::pt(0.0); ng];
        for s in &c.isources {
            let (p, q) = (
                self.group[node_of(s.pos, self.n)],
                self.group[node_of(s.neg, self.n)],
            );
            inj[p] = inj[p].add(Iv::pt(s.value));
            inj[q] = inj[q].sub(Iv::pt(s.value));
        }
        // A floating component must receive no net injection, exactly.
        let comp: Vec<usize> = (0..ng).map(|g| uf.find(g)).collect();
        // (Its root's KCL equation is then implied by the others.) The net
        // injection is summed in intervals: exact sums of floats stay points.
        let ground_comp = comp[self.ground_group];
        let mut net = vec![Iv::pt(0.0); ng];
        for s in &c.isources {
            let (p, q) = (
                self.group[node_of(s.pos, self.n)],
                self.group[node_of(s.neg, self.n)],
            );
            if comp[p] != comp[q] {
                net[comp[p]] = net[comp[p]].sub(Iv::pt(s.value));
                net[comp[q]] = net[comp[q]].add(Iv::pt(s.value));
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
        let mut seen = vec![false; ng];
        let mut bfs: Vec<(usize, usize)> = Vec::with_capacity(ng); // (group, parent edge)
        let roots: Vec<usize> = std::iter::once(self.ground_group).chain(0..ng).collect();
        for &r in &roots {
            if seen[r] {
                continue;
            }
            seen[r] = true;
            bfs.push((r, usize::MAX));
            let mut head = bfs.len() - 1;
            while head < bfs.len() {
                let (u, _) = bfs[head];
                head += 1;
                for &(w, k) in &tree_adj[u] {
                    if !seen[w] {
                        seen[w] = true;
                        bfs.push((w, k));
                    }
                }
            }
        }
        // Net current leaving each group through non-forest edges + sources.
        let mut out = inj;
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
        let mut imb = vec![Iv::pt(0.0); self.n + 1];
        for (k, e) in c.edges.iter().enumerate() {
            let (a, b) = (node_of(e.a, self.n), node_of(e.b, self.n));
            imb[a] = imb[a].add(mu[k]);
            imb[b] = imb[b].sub(mu[k]);
        }
        for s in &c.isources {
            let (a, b) = (node_of(s.pos, self.n), node_of(s.neg, self.n));
            imb[a] = imb[a].add(Iv::pt(s.value));
            imb[b] = imb[b].sub(Iv::pt(s.value));
        }
        let mut j = vec![Iv::pt(0.0); c.vsources.len()];
        for &(s, child, par, child_is_pos) in self.src_tree.iter().rev() {
            let need = imb[child];
            j[s] = if child_is_pos { need } else { need.neg() };
            imb[par] = imb[par].add(need);
        }
        Ok((mu, j, correction, at_v))
    }

    /// Upper bound of Σ FY_k over the boxes v_k × μ_k: FY is convex in each
    /// argument, so its maximum over a box is at a corner.
    fn gap_sum(&self, v: &[Iv], mu: &[Iv]) -> Iv {
        let mut acc = Iv::pt(0.0);
        for (k, e) in self.c.edges.iter().enumerate() {
            let mut hi = 0.0f64;
            let mut lo = f64::INFINITY;
            // Where ψ stays on one side of μ over the whole box, FY is
            // monotone in each argument there and one corner is the
            // maximum: μ > ψ(v) everywhere makes FY decreasing in v and
            // increasing in μ. The test allows 8 ulps of error in ψ.
            let (p_lo, p_hi) = (e.func.eval(v[k].lo), e.func.eval(v[k].hi));
            let marg = |x: f64| 8.0 * f64::EPSILON * x.abs();
            let (vl, vh, ml, mh) = (v[k].lo, v[k].hi, mu[k].lo, mu[k].hi);
            let (vv, mm): ([f64; 2], [f64; 2]);
            let (nv, nm);
            if p_hi + marg(p_hi) < ml {
                (vv, mm, nv, nm) = ([vl, vl], [mh, mh], 1, 1);
            } else if p_lo - marg(p_lo) > mh {
                (vv, mm, nv, nm) = ([vh, vh], [ml, ml], 1, 1);
            } else {
                vv = [vl, vh];
                mm = [ml, mh];
                nv = if vl == vh { 1 } else { 2 };
                nm = if ml == mh { 1 } else { 2 };
            }
            let (vs, ms) = (&vv[..nv], &mm[..nm]);
            for &a in vs {
                for &b in ms {
                    let g = e.func.fenchel_gap(a, b).unwrap_or(Iv::pt(f64::INFINITY));
                    hi = hi.max(g.sup());
                    lo = lo.min(g.inf().max(0.0));
                }
            }
            acc = acc.add(Iv::new(lo, hi));
        }
        acc
    }

    /// The certificate of an operating point with node potentials `y`.
    pub fn op(&self, y: &[f64]) -> Result<OpCertificate, NoCertificate> {
        let c = self.c;
        let vals: Vec<f64> = c.vsources.iter().map(|s| s.value).collect();
        let v = self.tensions(y, &vals);
        let (mu, j, correction, _) = self.exact_flows(&v)?;
        let gap = self.gap_sum(&v, &mu);
        // P(y): G is convex, so its maximum over v's box is at an end.
        let mut p = Iv::pt(0.0);
        for (k, e) in c.edges.iter().enumerate() {
            let g1 = e.func.cocontent_iv(v[k].lo).expect("checked");
            let g2 = e.func.cocontent_iv(v[k].hi).expect("checked");
            p = p.add(Iv::new(g1.lo.min(g2.lo), g1.hi.max(g2.hi)));
        }
        for s in &c.isources {
            let a = self.potential(y, node_of(s.pos, self.n), &vals);
            let b = self.potential(y, node_of(s.neg, self.n), &vals);
            p = p.add(a.sub(b).scale(s.value));
        }
        // D(μ, j): F is convex, so its maximum over μ's box is at an end.
        let mut d = Iv::pt(0.0);
        for (s, js) in j.iter().enumerate() {
            d = d.add(js.scale(c.vsources[s].value));
        }
        for (k, e) in c.edges.iter().enumerate() {
            let f1 = e.func.content_iv(mu[k].lo).expect("checked");
            let f2 = e.func.content_iv(mu[k].hi).expect("checked");
            d = d.sub(Iv::new(f1.lo.min(f2.lo), f1.hi.max(f2.hi)));
        }
        let g = gap.sup();
        let tension_error = self
            .slopes
            .iter()
            .map(|&(lo, _)| (lo > 0.0).then(|| (2.0 * g / lo).sqrt() * (1.0 + 1e-12)))
            .collect();
        let flow_error = self
            .slopes
            .iter()
            .zip(&mu)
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
        let c = self.c;
        let mut vals: Vec<f64> = c.vsources.iter().map(|s| s.value).collect();
        vals[sweep] = value;
        let v = self.tensions(y, &vals);
        let (mu, j, _, at_v) = self.exact_flows(&v)?;
        let jb = j[sweep];
        // d = Eᵀt with t exactly feasible: the group roots move by t(root),
        // the nodes offset by the sweep source by ±1 on top.
        let dpot: Vec<Iv> = (0..=self.n)
            .map(|i| {
                let r = self.root[self.group[i]];
                let mut p = if r == self.n {
                    Iv::pt(0.0)
                } else {
                    Iv::pt(t[r])
                };
                for &(s, sg) in &self.offsets[i] {
                    if s == sweep {
                        p = p.add(Iv::pt(sg));
                    }
                }
                p
            })
            .collect();
        let d: Vec<Iv> = c
            .edges
            .iter()
            .map(|e| dpot[node_of(e.a, self.n)].sub(dpot[node_of(e.b, self.n)]))
            .collect();
        // The step: the gap and the curvature estimated at the midpoints,
        // the gap to second order, (μ − ψ(v))²/(2ψ'), from the values the
        // flows were built from (an edge off the forest contributes 0).
        let mut gap0 = 0.0;
        let mut curv = 0.0;
        let mut singular = false;
        let dmax = d.iter().fold(0.0f64, |a, x| a.max(x.mag()));
        for (k, e) in c.edges.iter().enumerate() {
            let (i, s) = at_v[k];
            let dm = mu[k].mid() - i;
            if dm != 0.0 {
                gap0 += if s > 0.0 && s.is_finite() {
                    dm * dm / (2.0 * s)
                } else {
                    e.func
                        .fenchel_gap(v[k].mid(), mu[k].mid())
                        .map(|g| g.mid())
                        .unwrap_or(f64::INFINITY)
                };
            }
            let dk = d[k].mid();
            if dk != 0.0 {
                if s.is_finite() {
                    curv += s * dk * dk;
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
        let hs: Vec<f64> = if singular {
            [1.0, 1.0 / 16.0, 1.0 / 256.0, 1.0 / 4096.0]
                .iter()
                .map(|f| (h * f).max(floor))
                .collect()
        } else {
            vec![h]
        };
        let bound = |sign: f64, h: f64| -> Iv {
            let hv = Iv::pt(h).scale(sign);
            let vp: Vec<Iv> = v
                .iter()
                .zip(&d)
                .map(|(vk, dk)| vk.add(dk.mul(hv)))
                .collect();
            self.gap_sum(&vp, &mu).div(Iv::pt(h))
        };
        let (mut up, mut dn, mut h_up) = (f64::INFINITY, f64::INFINITY, h);
        for &h in &hs {
            let u = bound(1.0, h).sup();
            if u < up {
                (up, h_up) = (u, h);
            }
            dn = dn.min(bound(-1.0, h).sup());
        }
        if std::env::var_os("SNCIRCUIT_CERT_DEBUG").is_some() {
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
}
