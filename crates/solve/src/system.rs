//! The nodal system of a circuit: which potentials are unknowns, how edges
//! stamp into the sparse Jacobian, and residual evaluation.
//!
//! Voltage sources are eliminated: nodes joined by voltage sources form a
//! *group* with one unknown (the potential of its root node); the other
//! members sit at fixed offsets from it. A group that contains ground has no
//! unknown. A connected component with no DC path to ground (the usual case
//! for the paper's RC networks, whose only path to ground is through
//! capacitors) is *pinned*: one of its groups is held at 0 V, and the
//! potentials of that component are reported relative to it.
//!
//! Edge k with tension v = y(a) − y(b) carries ψ_k(v) from a to b. The
//! residual of an unknown's group is the current leaving the group through
//! edges minus the current injected by current sources, so the Jacobian is
//! E·diag(ψ')·Eᵀ restricted to the unknowns: symmetric, Laplacian-patterned.

use crate::graph::{bfs_forest, UnionFind};
use crate::linsys::SymPattern;
use sncircuit_model::{Circuit, Component, Term};
use std::sync::Arc;

/// The rounding floor's tension part is capped at this fraction of the
/// largest current at a node: a slope so steep that the potentials' last bit
/// moves more current than that (a Josephson junction with ic = 10³⁰⁸, seen
/// by the mutation test) means the state is not resolved, not that the
/// test may be relaxed.
pub const SPREAD_CAP: f64 = 1e-6;
/// What the solver may change in the circuit: a source value (sweeps) or a
/// scale on all sources (source stepping).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SweepParam {
    /// The value of voltage source `i` (index in `Circuit::vsources`).
    VSource(usize),
    /// The value of current source `i`.
    ISource(usize),
}

/// A component with no DC path to ground, held at 0 V at `reference`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Pin {
    pub nodes: Vec<usize>,
    pub reference: usize,
}

#[derive(Debug, Clone, thiserror::Error)]
pub enum SystemError {
    #[error("voltage sources {0} form a loop")]
    SourceLoop(String),
}

#[derive(Debug, Clone, Copy)]
struct EdgeStamp {
    /// Unknown of each end (None: fixed).
    va: Option<u32>,
    vb: Option<u32>,
    /// Node of each end (None: ground).
    na: Option<u32>,
    nb: Option<u32>,
    s_aa: usize,
    s_bb: usize,
    s_ab: usize,
}

/// The nodal system.
#[derive(Debug, Clone)]
pub struct System {
    pub nvar: usize,
    pub nnodes: usize,
    /// Per node: its unknown (None when fixed or pinned).
    pub node_var: Vec<Option<u32>>,
    /// Per node: offset terms (source index, sign) to its group root.
    offset_terms: Vec<Vec<(usize, f64)>>,
    /// Current values of the voltage sources.
    pub vsrc: Vec<f64>,
    /// Current values of the current sources.
    pub isrc: Vec<f64>,
    isrc_terms: Vec<(Option<u32>, Option<u32>)>,
    edges: Vec<EdgeStamp>,
    pub pattern: Arc<SymPattern>,
    /// Capacitance of each unknown's group (Σ C of its nodes).
    pub cap: Vec<f64>,
    /// Number of nodes in each unknown's group.
    pub group_size: Vec<f64>,
    pub pins: Vec<Pin>,
    /// Voltage-source trees: (source, child node, parent term, child is pos)
    /// in BFS order, used to recover source currents.
    src_tree: SourceTree,
    /// Scale on every source (source stepping).
    pub source_scale: f64,
    /// The relative KCL test's scale per unknown: max|current| at DC (the
    /// acceptance test of [`crate::verify`]), Σ|current| in transients,
    /// where the scale also holds the capacitor current (see
    /// [`System::residual`]).
    pub scale_by_sum: bool,
    /// Per node: the number of edges at it (for messages).
    pub degree: Vec<u32>,
    /// Nodes collapsed onto others by the hanging-block reduction.
    pub collapsed: usize,
}

impl System {
    /// Builds the system. `prefer_root` names nodes that should become
    /// group roots / pinned references when possible (e.g. the Q terminal of
    /// a sweep).
    pub fn new(c: &Circuit, prefer_root: &[usize]) -> Result<System, SystemError> {
        Self::build(c, prefer_root, false, true)
    }

    /// The system for transients: every group is an unknown (floating
    /// components are not pinned: their capacitors hold them).
    pub fn new_transient(c: &Circuit) -> Result<System, SystemError> {
        Self::build(c, &[], false, false)
    }

    /// Like [`System::new`], collapsing hanging blocks that carry no current
    /// at DC (see [`crate::prune`]). For DC analyses only.
    pub fn new_dc(c: &Circuit, prefer_root: &[usize]) -> Result<System, SystemError> {
        Self::build(c, prefer_root, true, true)
    }

    /// The steps: the hanging-block aliases (DC only), the voltage-source
    /// groups ([`SourceGroups`]), the pinned references of floating
    /// components ([`pinned_roots`]), one unknown per free group
    /// ([`unknowns`]), then the sparsity pattern and the edge stamps
    /// ([`stamps`]).
    fn build(
        c: &Circuit,
        prefer_root: &[usize],
        prune: bool,
        pin: bool,
    ) -> Result<System, SystemError> {
        let n = c.nodes.len();
        let (alias, collapsed) = if prune {
            crate::prune::hanging_aliases(c, prefer_root)
        } else {
            ((0..n).map(Some).collect(), 0)
        };
        let mut groups = SourceGroups::new(c, prefer_root)?;
        // Components through edges and sources, to find floating ones.
        let comps = c.components();
        let mut comp_of = vec![0usize; n];
        for (k, comp) in comps.iter().enumerate() {
            for &i in &comp.nodes {
                comp_of[i] = k;
            }
        }
        let pinned = if pin {
            pinned_roots(&comps, &comp_of, prefer_root, &alias, &mut groups)
        } else {
            vec![None; comps.len()]
        };
        let pins = comps
            .iter()
            .zip(&pinned)
            .filter_map(|(comp, r)| {
                r.map(|reference| Pin {
                    nodes: comp.nodes.clone(),
                    reference,
                })
            })
            .collect();
        let (node_var, nvar) = unknowns(&alias, &comp_of, &pinned, &mut groups);
        let SourceGroups {
            mut offset_terms,
            src_tree,
            ..
        } = groups;
        // Collapsed nodes follow the node they collapse onto.
        for i in 0..n {
            if alias[i] != Some(i) {
                match alias[i] {
                    Some(r) => offset_terms[i] = offset_terms[r].clone(),
                    None => offset_terms[i].clear(),
                }
            }
        }
        offset_terms.truncate(n);
        let mut cap = vec![0.0; nvar];
        let mut group_size = vec![0.0; nvar];
        for i in 0..n {
            if let Some(v) = node_var[i] {
                cap[v as usize] += c.nodes[i].capacitance;
                group_size[v as usize] += 1.0;
            }
        }
        let (pattern, edges, degree) = stamps(c, &node_var, nvar);
        let isrc_terms = c
            .isources
            .iter()
            .map(|s| {
                (
                    s.pos.node().map(|i| i as u32),
                    s.neg.node().map(|i| i as u32),
                )
            })
            .collect();
        Ok(System {
            nvar,
            nnodes: n,
            node_var,
            offset_terms,
            vsrc: c.vsources.iter().map(|s| s.value).collect(),
            isrc: c.isources.iter().map(|s| s.value).collect(),
            isrc_terms,
            edges,
            pattern,
            cap,
            group_size,
            pins,
            src_tree,
            source_scale: 1.0,
            scale_by_sum: !prune,
            degree,
            collapsed,
        })
    }

    /// Each current source's value as currently scaled (source stepping).
    pub fn isource_values(&self) -> Vec<f64> {
        self.isrc.iter().map(|v| v * self.source_scale).collect()
    }

    pub fn nedges(&self) -> usize {
        self.edges.len()
    }

    pub fn set_param(&mut self, p: SweepParam, value: f64) {
        match p {
            SweepParam::VSource(i) => self.vsrc[i] = value,
            SweepParam::ISource(i) => self.isrc[i] = value,
        }
    }

    pub fn param(&self, p: SweepParam) -> f64 {
        match p {
            SweepParam::VSource(i) => self.vsrc[i],
            SweepParam::ISource(i) => self.isrc[i],
        }
    }

    /// Node potentials from the unknowns.
    pub fn potentials(&self, x: &[f64], y: &mut [f64]) {
        for i in 0..self.nnodes {
            let mut v = match self.node_var[i] {
                Some(k) => x[k as usize],
                None => 0.0,
            };
            for &(s, sg) in &self.offset_terms[i] {
                v += sg * self.vsrc[s] * self.source_scale;
            }
            y[i] = v;
        }
    }

    /// Σ C_i·(offset of node i from its group's unknown) per unknown, for
    /// the present source values: a group's charge is cap·x + this. The
    /// transient needs it when voltage sources inside floating groups
    /// change with time.
    pub fn offset_charge(&self, node_cap: &[f64], out: &mut [f64]) {
        out.iter_mut().for_each(|v| *v = 0.0);
        for i in 0..self.nnodes {
            let Some(k) = self.node_var[i] else { continue };
            let mut off = 0.0;
            for &(s, sg) in &self.offset_terms[i] {
                off += sg * self.vsrc[s] * self.source_scale;
            }
            out[k as usize] += node_cap[i] * off;
        }
    }

    /// d y / d p for a sweep parameter at fixed unknowns.
    pub fn potentials_dparam(&self, p: SweepParam, dy: &mut [f64]) {
        for i in 0..self.nnodes {
            let mut v = 0.0;
            if let SweepParam::VSource(s0) = p {
                for &(s, sg) in &self.offset_terms[i] {
                    if s == s0 {
                        v += sg * self.source_scale;
                    }
                }
            }
            dy[i] = v;
        }
    }

    /// Tension of every edge from node potentials.
    pub fn tensions(&self, y: &[f64], v: &mut [f64]) {
        for (k, e) in self.edges.iter().enumerate() {
            let ya = e.na.map(|i| y[i as usize]).unwrap_or(0.0);
            let yb = e.nb.map(|i| y[i as usize]).unwrap_or(0.0);
            v[k] = ya - yb;
        }
    }

    /// Tension change of edge k for an unknown change dx (fixed sources).
    #[inline]
    pub fn dtension(&self, k: usize, dx: &[f64]) -> f64 {
        let e = &self.edges[k];
        e.va.map(|a| dx[a as usize]).unwrap_or(0.0) - e.vb.map(|b| dx[b as usize]).unwrap_or(0.0)
    }

    /// Residual per unknown: Σ edge currents leaving the group − injections.
    /// Also records the scale of the relative KCL test per unknown in
    /// `scale`. At DC it is max|term|: the test is |r| ≤ reltol·max|current
    /// at the node| + abstol, the one [`crate::verify`] applies to every
    /// returned state (a sum of |terms| would let a series chain carrying I
    /// keep a residual of 2·reltol·I). Transients keep SPICE's sum of
    /// |terms| with the capacitor current ([`System::scale_by_sum`]).
    pub fn residual(&self, i: &[f64], r: &mut [f64], scale: &mut [f64]) {
        r.iter_mut().for_each(|v| *v = 0.0);
        scale.iter_mut().for_each(|v| *v = 0.0);
        let sum = self.scale_by_sum;
        let acc = |s: &mut f64, c: f64| {
            if sum {
                *s += c.abs()
            } else {
                *s = s.max(c.abs())
            }
        };
        for (k, e) in self.edges.iter().enumerate() {
            let c = i[k];
            if let Some(a) = e.va {
                r[a as usize] += c;
                acc(&mut scale[a as usize], c);
            }
            if let Some(b) = e.vb {
                r[b as usize] -= c;
                acc(&mut scale[b as usize], c);
            }
        }
        for (s, &(p, q)) in self.isrc_terms.iter().enumerate() {
            let val = self.isrc[s] * self.source_scale;
            // The source draws `val` from p and delivers it to q.
            if let Some(v) = p.and_then(|p| self.node_var[p as usize]) {
                r[v as usize] += val;
                acc(&mut scale[v as usize], val);
            }
            if let Some(v) = q.and_then(|q| self.node_var[q as usize]) {
                r[v as usize] -= val;
                acc(&mut scale[v as usize], val);
            }
        }
    }

    /// The rounding error of each unknown's KCL residual: 4ε per current
    /// summed, and for a voltage-controlled edge (`cc[k]` false) the
    /// current's error from its tension's rounding, |ψ'|·4ε·(|y_a| + |y_b|),
    /// the latter capped at [`SPREAD_CAP`] times the largest current at the
    /// unknown. No test asks for a residual below this floor: it is what the
    /// potentials, held in floating point, can pin (with SPICE's tolerances
    /// it matters only for abstol ≲ 10⁻¹³).
    pub fn rounding_floor(&self, i: &[f64], g: &[f64], cc: &[bool], y: &[f64], floor: &mut [f64]) {
        const E4: f64 = 4.0 * f64::EPSILON;
        let n = floor.len();
        let mut spread = vec![0.0f64; n];
        let mut big = vec![0.0f64; n];
        floor.iter_mut().for_each(|v| *v = 0.0);
        let pot = |n: Option<u32>| n.map(|n| y[n as usize].abs()).unwrap_or(0.0);
        for (k, e) in self.edges.iter().enumerate() {
            let t = if cc[k] {
                0.0
            } else {
                g[k].abs() * E4 * (pot(e.na) + pot(e.nb))
            };
            for v in [e.va, e.vb].into_iter().flatten() {
                let v = v as usize;
                floor[v] += E4 * i[k].abs();
                spread[v] += t;
                big[v] = big[v].max(i[k].abs());
            }
        }
        for v in 0..n {
            floor[v] += spread[v].min(SPREAD_CAP * big[v]);
        }
    }

    /// d residual / d p at fixed unknowns, given edge slopes `g`.
    pub fn residual_dparam(&self, p: SweepParam, g: &[f64], dy: &[f64], out: &mut [f64]) {
        out.iter_mut().for_each(|v| *v = 0.0);
        match p {
            SweepParam::VSource(_) => {
                for (k, e) in self.edges.iter().enumerate() {
                    let dya = e.na.map(|i| dy[i as usize]).unwrap_or(0.0);
                    let dyb = e.nb.map(|i| dy[i as usize]).unwrap_or(0.0);
                    let dv = dya - dyb;
                    if dv == 0.0 {
                        continue;
                    }
                    let d = g[k] * dv;
                    if let Some(a) = e.va {
                        out[a as usize] += d;
                    }
                    if let Some(b) = e.vb {
                        out[b as usize] -= d;
                    }
                }
            }
            SweepParam::ISource(s) => {
                let (p, q) = self.isrc_terms[s];
                if let Some(v) = p.and_then(|p| self.node_var[p as usize]) {
                    out[v as usize] += self.source_scale;
                }
                if let Some(v) = q.and_then(|q| self.node_var[q as usize]) {
                    out[v as usize] -= self.source_scale;
                }
            }
        }
    }

    /// Stamps edge slopes into Jacobian values (lower triangle).
    pub fn stamp(&self, g: &[f64], values: &mut [f64]) {
        values.iter_mut().for_each(|v| *v = 0.0);
        for (k, e) in self.edges.iter().enumerate() {
            let gk = g[k];
            if e.s_aa != usize::MAX {
                values[e.s_aa] += gk;
            }
            if e.s_bb != usize::MAX {
                values[e.s_bb] += gk;
            }
            if e.s_ab != usize::MAX {
                values[e.s_ab] -= gk;
            }
        }
    }

    /// Per-node current imbalance (edges leaving − injections), used to
    /// recover voltage-source currents.
    pub fn node_imbalance(&self, i: &[f64]) -> Vec<f64> {
        let mut r = vec![0.0; self.nnodes];
        for (k, e) in self.edges.iter().enumerate() {
            if let Some(a) = e.na {
                r[a as usize] += i[k];
            }
            if let Some(b) = e.nb {
                r[b as usize] -= i[k];
            }
        }
        for (s, &(p, q)) in self.isrc_terms.iter().enumerate() {
            let val = self.isrc[s] * self.source_scale;
            if let Some(p) = p {
                r[p as usize] += val;
            }
            if let Some(q) = q {
                r[q as usize] -= val;
            }
        }
        r
    }

    /// Current delivered by each voltage source out of its + terminal into
    /// the circuit (so that the network's flow in at + is positive).
    /// (The walk over the source forest is [`crate::branch`]'s, shared
    /// with the transient's branch currents.)
    pub fn source_currents(&self, i: &[f64]) -> Vec<f64> {
        let mut imb = self.node_imbalance(i);
        let mut out = vec![0.0; self.vsrc.len()];
        crate::branch::distribute(&self.src_tree, &mut imb, &mut out);
        out
    }

    /// Σ_s I_s·(y(pos) − y(neg)) over current sources: minus the power they
    /// inject, the source part of the network's Lyapunov function.
    pub fn source_power(&self, y: &[f64]) -> f64 {
        let pot = |t: Option<u32>| t.map(|i| y[i as usize]).unwrap_or(0.0);
        self.isrc_terms
            .iter()
            .zip(&self.isrc)
            .map(|(&(p, q), v)| v * self.source_scale * (pot(p) - pot(q)))
            .sum()
    }

    /// Edge endpoints' nodes (for messages).
    /// The unknowns from node potentials: each group's root value is the
    /// potential of its first member minus that member's offset. Nodes fixed
    /// by sources keep their source-given potentials.
    pub fn unknowns_from(&self, y: &[f64]) -> Vec<f64> {
        let mut x = vec![0.0; self.nvar];
        let mut set = vec![false; self.nvar];
        let zero = vec![0.0; self.nvar];
        let mut off = vec![0.0; self.nnodes];
        self.potentials(&zero, &mut off);
        for n in 0..self.nnodes {
            if let Some(v) = self.node_var[n] {
                if !set[v as usize] {
                    x[v as usize] = y[n] - off[n];
                    set[v as usize] = true;
                }
            }
        }
        x
    }

    pub fn edge_nodes(&self, k: usize) -> (Option<usize>, Option<usize>) {
        let e = &self.edges[k];
        (e.na.map(|x| x as usize), e.nb.map(|x| x as usize))
    }

    /// The unknowns at the ends of edge k (None: fixed, or both ends in one
    /// group).
    #[inline]
    pub fn edge_vars(&self, k: usize) -> (Option<usize>, Option<usize>) {
        let e = &self.edges[k];
        (e.va.map(|x| x as usize), e.vb.map(|x| x as usize))
    }

    /// The edges at each unknown's group, CSR: the edges of unknown v are
    /// `edges[start[v]..start[v + 1]]`. An edge with both ends in one group
    /// is left out (it carries no current out of the group).
    pub fn var_edges(&self) -> (Vec<u32>, Vec<u32>) {
        let mut start = vec![0u32; self.nvar + 1];
        for k in 0..self.edges.len() {
            let (a, b) = self.edge_vars(k);
            for v in [a, b].into_iter().flatten() {
                start[v + 1] += 1;
            }
        }
        for v in 0..self.nvar {
            start[v + 1] += start[v];
        }
        let mut fill = start.clone();
        let mut edges = vec![0u32; start[self.nvar] as usize];
        for k in 0..self.edges.len() {
            let (a, b) = self.edge_vars(k);
            for v in [a, b].into_iter().flatten() {
                edges[fill[v] as usize] = k as u32;
                fill[v] += 1;
            }
        }
        (start, edges)
    }
}

/// The voltage-source groups: nodes joined by voltage sources, each set
/// with a root node (ground for the grounded one, else a preferred node,
/// else its smallest) and every member's offset from that root. Ground is
/// vertex `n`.
struct SourceGroups {
    /// The sets, over the nodes and ground.
    sets: UnionFind,
    /// The root node of each set, indexed by the set's union-find root
    /// (`usize::MAX` at other indices).
    root_of_set: Vec<usize>,
    /// Per node (and ground): offset terms (source index, sign) to its
    /// group root.
    offset_terms: Vec<Vec<(usize, f64)>>,
    /// The source tree, in BFS order.
    src_tree: SourceTree,
}

/// Voltage-source trees: (source, child node, parent node or `None` for
/// ground, child is pos), parents before children.
pub(crate) type SourceTree = Vec<(usize, usize, Option<usize>, bool)>;

/// The voltage-source forest of `c` (roots: ground, else each group's
/// smallest node), as [`System::new_transient`] builds it.
pub(crate) fn source_tree(c: &Circuit) -> Result<SourceTree, SystemError> {
    Ok(SourceGroups::new(c, &[])?.src_tree)
}

impl SourceGroups {
    fn new(c: &Circuit, prefer_root: &[usize]) -> Result<SourceGroups, SystemError> {
        let n = c.nodes.len();
        let g = n;
        let (mut sets, ends) = Self::join(c)?;
        let mut root_of_set = vec![usize::MAX; n + 1];
        let ground_set = sets.find(g);
        root_of_set[ground_set] = g;
        for i in prefer_root.iter().copied().chain(0..n) {
            let r = sets.find(i);
            if root_of_set[r] == usize::MAX {
                root_of_set[r] = i;
            }
        }
        let mut roots: Vec<usize> = root_of_set
            .iter()
            .copied()
            .filter(|&r| r != usize::MAX)
            .collect();
        roots.sort();
        // y(pos) − y(neg) = V_s: each member's offset is its forest path.
        let forest = bfs_forest(n + 1, &ends, roots);
        let src_tree = forest
            .edges
            .iter()
            .map(|&(s, child, parent, child_is_pos)| {
                (s, child, (parent != g).then_some(parent), child_is_pos)
            })
            .collect();
        Ok(SourceGroups {
            sets,
            root_of_set,
            offset_terms: forest.path,
            src_tree,
        })
    }

    /// Joins the ends (pos, neg) of every voltage source; a source whose
    /// ends are already joined closes a loop. Returns the sets and the
    /// sources' ends.
    fn join(c: &Circuit) -> Result<(UnionFind, Vec<(usize, usize)>), SystemError> {
        let n = c.nodes.len();
        let idx = |t: Term| t.node().unwrap_or(n);
        let mut sets = UnionFind::new(n + 1);
        let mut ends = Vec::with_capacity(c.vsources.len());
        for (s, src) in c.vsources.iter().enumerate() {
            let (a, b) = (idx(src.pos), idx(src.neg));
            let ra = sets.find(a);
            if !sets.union(a, b) {
                // Report the loop: the sources already joining a and b, plus this one.
                let names: Vec<String> = c
                    .vsources
                    .iter()
                    .take(s + 1)
                    .filter(|o| sets.find(idx(o.pos)) == ra)
                    .map(|o| o.name.clone())
                    .collect();
                return Err(SystemError::SourceLoop(names.join(", ")));
            }
            ends.push((a, b));
        }
        Ok((sets, ends))
    }

    /// The root node of the group holding node `i` (ground: `n`).
    fn root(&mut self, i: usize) -> usize {
        let set = self.sets.find(i);
        self.root_of_set[set]
    }
}

/// The pinned reference of each floating component (`None` for grounded
/// ones): the root of the group holding its preferred node (after
/// collapse), else its first node.
fn pinned_roots(
    comps: &[Component],
    comp_of: &[usize],
    prefer_root: &[usize],
    alias: &[Option<usize>],
    groups: &mut SourceGroups,
) -> Vec<Option<usize>> {
    let n = comp_of.len();
    comps
        .iter()
        .enumerate()
        .map(|(k, comp)| {
            if comp.grounded {
                return None;
            }
            let pref = prefer_root
                .iter()
                .copied()
                .find(|&p| p < n && comp_of[p] == k)
                .unwrap_or(comp.nodes[0]);
            let pref = alias[pref].unwrap_or(pref);
            Some(groups.root(pref))
        })
        .collect()
}

/// One unknown per group that is neither grounded nor the pinned group of
/// its component, numbered in node order; collapsed nodes take the unknown
/// of the node they collapse onto (none when that is ground). Returns each
/// node's unknown and the number of unknowns.
fn unknowns(
    alias: &[Option<usize>],
    comp_of: &[usize],
    pinned: &[Option<usize>],
    groups: &mut SourceGroups,
) -> (Vec<Option<u32>>, usize) {
    let n = alias.len();
    let g = n;
    let mut var_of_root = vec![u32::MAX; n + 1];
    let mut node_var = vec![None; n];
    let mut nvar = 0u32;
    for i in 0..n {
        if alias[i] != Some(i) {
            continue;
        }
        let root = groups.root(i);
        if root == g || pinned[comp_of[i]] == Some(root) {
            continue;
        }
        if var_of_root[root] == u32::MAX {
            var_of_root[root] = nvar;
            nvar += 1;
        }
        node_var[i] = Some(var_of_root[root]);
    }
    for i in 0..n {
        if alias[i] != Some(i) {
            node_var[i] = alias[i].and_then(|r| node_var[r]);
        }
    }
    (node_var, nvar as usize)
}

/// The Jacobian's pattern over the unknowns, every edge's stamp slots, and
/// the number of edges at each node.
fn stamps(
    c: &Circuit,
    node_var: &[Option<u32>],
    nvar: usize,
) -> (Arc<SymPattern>, Vec<EdgeStamp>, Vec<u32>) {
    let var = |t: Term| t.node().and_then(|i| node_var[i]);
    let mut pairs = Vec::new();
    for e in &c.edges {
        if let (Some(a), Some(b)) = (var(e.a), var(e.b)) {
            if a != b {
                pairs.push((a as usize, b as usize));
            }
        }
    }
    let pattern = Arc::new(SymPattern::new(nvar, &pairs));
    let mut degree = vec![0u32; node_var.len()];
    let edges = c
        .edges
        .iter()
        .map(|e| {
            for t in [e.a, e.b] {
                if let Some(i) = t.node() {
                    degree[i] += 1;
                }
            }
            let (va, vb) = (var(e.a), var(e.b));
            let same = va.is_some() && va == vb;
            EdgeStamp {
                va: if same { None } else { va },
                vb: if same { None } else { vb },
                na: e.a.node().map(|i| i as u32),
                nb: e.b.node().map(|i| i as u32),
                s_aa: va
                    .filter(|_| !same)
                    .map(|a| pattern.diag_slot(a as usize))
                    .unwrap_or(usize::MAX),
                s_bb: vb
                    .filter(|_| !same)
                    .map(|b| pattern.diag_slot(b as usize))
                    .unwrap_or(usize::MAX),
                s_ab: match (va, vb) {
                    (Some(a), Some(b)) if a != b => pattern.slot(a as usize, b as usize),
                    _ => usize::MAX,
                },
            }
        })
        .collect();
    (pattern, edges, degree)
}
