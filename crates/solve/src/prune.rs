//! Exact DC reduction of hanging blocks.
//!
//! Split the circuit graph (edges and sources, ground a vertex) into
//! biconnected blocks. A block that lies on no path between two blocks
//! holding a source carries no current at DC: cutting the graph at the
//! articulation vertex that joins it to the rest leaves a side without
//! sources, so KCL on that side makes the current through the cut zero, and
//! by Tellegen's theorem inside the block Σ v_k·ψ_k(v_k) = 0. If every edge
//! of the block is positive (v·ψ(v) ≥ 0) with ψ(0) = 0, all of its tensions
//! can therefore be taken as 0 — the only choice for strictly positive
//! edges, a valid one in dead zones. Such a block collapses onto its
//! articulation vertex.
//!
//! This removes exactly the parts of a network whose Newton equations are
//! degenerate for power-law edges (zero current and infinite slope at the
//! solution) — e.g. everything in the paper's section V network that is not
//! on the v1–v4 path during an Algorithm 1 sweep.

use crate::graph::{blocks, UnionFind};
use sncircuit_model::{Circuit, Term};

/// For each node, the node it is collapsed onto (itself if kept), or `None`
/// when it collapses onto ground. Also returns how many nodes were collapsed.
///
/// The steps: the circuit's elements as a graph (`Elements`), its blocks
/// ([`crate::graph::blocks`], searched from the preferred roots, then
/// ground), what each block holds (`BlockSets`), which blocks are
/// essential (`BlockSets::essential`), and the collapse of the prunable
/// rest onto representatives (`collapse`).
pub fn hanging_aliases(c: &Circuit, root_pref: &[usize]) -> (Vec<Option<usize>>, usize) {
    let n = c.nodes.len();
    let g = n;
    let el = Elements::of(c);
    // Roots: preferred reference nodes first, then ground, then the rest.
    let mut first: Vec<usize> = root_pref.iter().copied().filter(|&p| p < n).collect();
    first.push(g);
    let b = blocks(n + 1, &el.ends, &first);
    let sets = BlockSets::new(&el, &b.of_edge, b.count, n + 1);
    let alive = sets.essential();
    collapse(&sets, &alive, &b.disc, g)
}

/// The elements of a circuit as graph edges, ground the vertex `n`: its
/// edges, then its voltage and current sources.
struct Elements {
    /// The vertices each element joins.
    ends: Vec<(usize, usize)>,
    /// The element is a source.
    source: Vec<bool>,
    /// The element may collapse: a positive edge with ψ(0) = 0.
    prunable: Vec<bool>,
}

impl Elements {
    fn of(c: &Circuit) -> Elements {
        let g = c.nodes.len();
        let idx = |t: Term| t.node().unwrap_or(g);
        let m = c.edges.len() + c.vsources.len() + c.isources.len();
        let mut el = Elements {
            ends: Vec::with_capacity(m),
            source: Vec::with_capacity(m),
            prunable: Vec::with_capacity(m),
        };
        for e in &c.edges {
            let t = e.func.traits();
            el.ends.push((idx(e.a), idx(e.b)));
            el.source.push(false);
            el.prunable
                .push(t.sign.is_positive() && e.func.eval(0.0) == 0.0);
        }
        for s in c.vsources.iter().chain(&c.isources) {
            el.ends.push((idx(s.pos), idx(s.neg)));
            el.source.push(true);
            el.prunable.push(false);
        }
        el
    }
}

/// What each block holds, and the blocks at each vertex (a vertex in two or
/// more blocks is an articulation vertex: a node of the block-cut tree).
struct BlockSets {
    /// The block holds a source.
    marked: Vec<bool>,
    /// Every element of the block may collapse.
    prunable: Vec<bool>,
    /// The vertices of each block, sorted.
    verts: Vec<Vec<usize>>,
    /// The blocks at each vertex.
    vblocks: Vec<Vec<usize>>,
}

impl BlockSets {
    /// A self-loop's block has no vertices: it joins nothing, so it neither
    /// marks nor keeps anything.
    fn new(el: &Elements, of_edge: &[usize], nblocks: usize, nv: usize) -> BlockSets {
        let mut marked = vec![false; nblocks];
        let mut prunable = vec![true; nblocks];
        let mut verts: Vec<Vec<usize>> = vec![Vec::new(); nblocks];
        for (k, &(u, v)) in el.ends.iter().enumerate() {
            if u == v {
                continue;
            }
            let b = of_edge[k];
            marked[b] |= el.source[k];
            prunable[b] &= el.prunable[k];
            verts[b].push(u);
            verts[b].push(v);
        }
        for v in verts.iter_mut() {
            v.sort_unstable();
            v.dedup();
        }
        let mut vblocks: Vec<Vec<usize>> = vec![Vec::new(); nv];
        for (b, vs) in verts.iter().enumerate() {
            for &v in vs {
                vblocks[v].push(b);
            }
        }
        BlockSets {
            marked,
            prunable,
            verts,
            vblocks,
        }
    }

    /// Which nodes of the block-cut tree (blocks `0..nblocks`, then vertex
    /// `v` as `nblocks + v`) lie on a path between two marked blocks: strip
    /// unmarked leaves repeatedly; what remains spans the marked blocks.
    /// Components with no marked block vanish entirely.
    fn essential(&self) -> Vec<bool> {
        let nblocks = self.verts.len();
        let nv = self.vblocks.len();
        let tn = nblocks + nv;
        let cut = |v: usize| self.vblocks[v].len() >= 2;
        let mut tdeg = vec![0usize; tn];
        for (v, bs) in self.vblocks.iter().enumerate() {
            if cut(v) {
                tdeg[nblocks + v] = bs.len();
                for &b in bs {
                    tdeg[b] += 1;
                }
            }
        }
        let mut alive = vec![true; tn];
        let mut queue: Vec<usize> = (0..nblocks)
            .filter(|&b| !self.marked[b] && tdeg[b] <= 1)
            .collect();
        for v in 0..nv {
            if !cut(v) {
                alive[nblocks + v] = false;
            }
        }
        let mut neigh: Vec<usize> = Vec::new();
        while let Some(t) = queue.pop() {
            if !alive[t] {
                continue;
            }
            alive[t] = false;
            neigh.clear();
            if t < nblocks {
                neigh.extend(
                    self.verts[t]
                        .iter()
                        .filter(|&&v| cut(v))
                        .map(|&v| nblocks + v),
                );
            } else {
                neigh.extend_from_slice(&self.vblocks[t - nblocks]);
            }
            for &u in &neigh {
                if !alive[u] {
                    continue;
                }
                tdeg[u] -= 1;
                let is_leaf = tdeg[u] <= 1;
                let keep = u < nblocks && self.marked[u];
                if is_leaf && !keep {
                    queue.push(u);
                }
            }
        }
        alive
    }
}

/// Unions the vertices of every prunable non-essential block and maps each
/// node to its set's representative: the vertex discovered first (closest
/// to the search root, which is the preferred reference / ground), except
/// that a vertex on an essential block wins. `g` is ground.
fn collapse(
    sets: &BlockSets,
    alive: &[bool],
    disc: &[usize],
    g: usize,
) -> (Vec<Option<usize>>, usize) {
    let nv = sets.vblocks.len();
    let n = nv - 1;
    let mut uf = UnionFind::new(nv);
    let mut collapsed_any = false;
    for (b, vs) in sets.verts.iter().enumerate() {
        if alive[b] || sets.marked[b] || !sets.prunable[b] || vs.is_empty() {
            continue;
        }
        collapsed_any = true;
        for w in vs.windows(2) {
            uf.union(w[0], w[1]);
        }
    }
    if !collapsed_any {
        return ((0..n).map(Some).collect(), 0);
    }
    let mut rep = vec![usize::MAX; nv];
    let on_essential = |v: usize| sets.vblocks[v].iter().any(|&b| alive[b] || sets.marked[b]);
    for v in 0..nv {
        let r = uf.find(v);
        let better = match rep[r] {
            usize::MAX => true,
            cur => {
                let (ev, ec) = (on_essential(v), on_essential(cur));
                (ev && !ec) || (ev == ec && (v == g || (cur != g && disc[v] < disc[cur])))
            }
        };
        if better {
            rep[r] = v;
        }
    }
    let mut count = 0;
    let out = (0..n)
        .map(|v| {
            let r = rep[uf.find(v)];
            if r != v {
                count += 1;
            }
            (r != g).then_some(r)
        })
        .collect();
    (out, count)
}
