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

use sncircuit_model::{Circuit, Term};

/// For each node, the node it is collapsed onto (itself if kept), or `None`
/// when it collapses onto ground. Also returns how many nodes were collapsed.
pub fn hanging_aliases(c: &Circuit, root_pref: &[usize]) -> (Vec<Option<usize>>, usize) {
    let n = c.nodes.len();
    let g = n;
    let nv = n + 1;
    let idx = |t: Term| t.node().unwrap_or(g);
    // Elements: (u, v, is_source, prunable)
    let mut el: Vec<(usize, usize, bool, bool)> =
        Vec::with_capacity(c.edges.len() + c.vsources.len() + c.isources.len());
    for e in &c.edges {
        let t = e.func.traits();
        let ok = t.sign.is_positive() && e.func.eval(0.0) == 0.0;
        el.push((idx(e.a), idx(e.b), false, ok));
    }
    for s in c.vsources.iter().chain(&c.isources) {
        el.push((idx(s.pos), idx(s.neg), true, false));
    }
    let mut adj_start = vec![0usize; nv + 1];
    for &(u, v, ..) in &el {
        adj_start[u + 1] += 1;
        adj_start[v + 1] += 1;
    }
    for i in 0..nv {
        adj_start[i + 1] += adj_start[i];
    }
    let mut fill = adj_start.clone();
    let mut adj = vec![(0usize, 0usize); adj_start[nv]];
    for (k, &(u, v, ..)) in el.iter().enumerate() {
        adj[fill[u]] = (v, k);
        fill[u] += 1;
        adj[fill[v]] = (u, k);
        fill[v] += 1;
    }
    // Iterative Hopcroft–Tarjan biconnected components (blocks of elements).
    let mut disc = vec![usize::MAX; nv];
    let mut low = vec![0usize; nv];
    let mut block_of_el = vec![usize::MAX; el.len()];
    let mut nblocks = 0usize;
    let mut time = 0usize;
    let mut estack: Vec<usize> = Vec::new();
    // Roots: preferred reference nodes first, then ground, then the rest.
    let mut order: Vec<usize> = root_pref.iter().copied().filter(|&p| p < n).collect();
    order.push(g);
    order.extend(0..n);
    let mut root_of_comp = vec![usize::MAX; nv];
    for &r in &order {
        if disc[r] != usize::MAX {
            continue;
        }
        disc[r] = time;
        low[r] = time;
        time += 1;
        root_of_comp[r] = r;
        // Stack frames: (vertex, parent element, next adjacency position).
        let mut stack: Vec<(usize, usize, usize)> = vec![(r, usize::MAX, adj_start[r])];
        while let Some(&mut (u, pe, ref mut pos)) = stack.last_mut() {
            if *pos < adj_start[u + 1] {
                let (w, k) = adj[*pos];
                *pos += 1;
                if k == pe {
                    continue;
                }
                if disc[w] == usize::MAX {
                    estack.push(k);
                    disc[w] = time;
                    low[w] = time;
                    time += 1;
                    root_of_comp[w] = r;
                    stack.push((w, k, adj_start[w]));
                } else if disc[w] < disc[u] {
                    estack.push(k);
                    low[u] = low[u].min(disc[w]);
                }
            } else {
                stack.pop();
                if let Some(&(p, _, _)) = stack.last() {
                    low[p] = low[p].min(low[u]);
                    if low[u] >= disc[p] {
                        // Pop a block ending with the tree element pe.
                        while let Some(k) = estack.pop() {
                            block_of_el[k] = nblocks;
                            if k == pe {
                                break;
                            }
                        }
                        nblocks += 1;
                    }
                }
            }
        }
    }
    // Blocks: vertices, flags.
    let mut marked = vec![false; nblocks];
    let mut prunable = vec![true; nblocks];
    let mut bverts: Vec<Vec<usize>> = vec![Vec::new(); nblocks];
    for (k, &(u, v, src, ok)) in el.iter().enumerate() {
        let b = block_of_el[k];
        if b == usize::MAX {
            continue;
        }
        if src {
            marked[b] = true;
        }
        if !ok {
            prunable[b] = false;
        }
        bverts[b].push(u);
        bverts[b].push(v);
    }
    for v in bverts.iter_mut() {
        v.sort_unstable();
        v.dedup();
    }
    // Block-cut tree: tree nodes 0..nblocks are blocks, nblocks+v are vertices.
    let mut vblocks: Vec<Vec<usize>> = vec![Vec::new(); nv];
    for (b, vs) in bverts.iter().enumerate() {
        for &v in vs {
            vblocks[v].push(b);
        }
    }
    let tn = nblocks + nv;
    let mut tdeg = vec![0usize; tn];
    for (v, bs) in vblocks.iter().enumerate() {
        if bs.len() >= 2 {
            tdeg[nblocks + v] = bs.len();
            for &b in bs {
                tdeg[b] += 1;
            }
        }
    }
    // Essential: strip unmarked leaves repeatedly; what remains spans the
    // marked blocks. Components with no marked block vanish entirely.
    let mut alive = vec![true; tn];
    let mut queue: Vec<usize> = (0..nblocks)
        .filter(|&b| !marked[b] && tdeg[b] <= 1)
        .collect();
    for v in 0..nv {
        if vblocks[v].len() < 2 {
            alive[nblocks + v] = false;
        }
    }
    while let Some(t) = queue.pop() {
        if !alive[t] {
            continue;
        }
        alive[t] = false;
        // neighbours
        let neigh: Vec<usize> = if t < nblocks {
            bverts[t]
                .iter()
                .filter(|&&v| vblocks[v].len() >= 2)
                .map(|&v| nblocks + v)
                .collect()
        } else {
            vblocks[t - nblocks].clone()
        };
        for u in neigh {
            if !alive[u] {
                continue;
            }
            tdeg[u] -= 1;
            let is_leaf = tdeg[u] <= 1;
            let keep = u < nblocks && marked[u];
            if is_leaf && !keep {
                queue.push(u);
            }
        }
    }
    // Union the vertices of every prunable non-essential block.
    let mut parent: Vec<usize> = (0..nv).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    let mut collapsed_any = false;
    for b in 0..nblocks {
        if alive[b] || marked[b] || !prunable[b] {
            continue;
        }
        collapsed_any = true;
        let vs = &bverts[b];
        for w in vs.windows(2) {
            let (a, c2) = (find(&mut parent, w[0]), find(&mut parent, w[1]));
            if a != c2 {
                parent[a] = c2;
            }
        }
    }
    if !collapsed_any {
        return ((0..n).map(Some).collect(), 0);
    }
    // Representative of each set: the vertex discovered first (closest to the
    // DFS root, which is the preferred reference / ground), except that a
    // vertex on an essential block wins.
    let mut rep = vec![usize::MAX; nv];
    let on_essential = |v: usize| vblocks[v].iter().any(|&b| alive[b] || marked[b]);
    for v in 0..nv {
        let r = find(&mut parent, v);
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
            let r = rep[find(&mut parent, v)];
            if r != v {
                count += 1;
            }
            (r != g).then_some(r)
        })
        .collect();
    (out, count)
}
