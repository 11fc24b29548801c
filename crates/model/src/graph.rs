//! Graph algorithms on a circuit's node graph, shared by every crate above
//! this one: disjoint sets ([`UnionFind`]) for components and source
//! groups, breadth-first forests with signed root paths ([`bfs_forest`])
//! for the potentials of voltage-source groups, and biconnected blocks
//! ([`blocks`]) for cycle questions and the hanging-block reduction.
//!
//! Vertices are `0..nv`; callers put ground at index `nv - 1` (one past the
//! last node), so an edge is a pair of plain indices.

/// Disjoint sets over `0..n` with path halving.
///
/// [`UnionFind::union`] keeps the smaller root, so the set a vertex lands in
/// is named the same whichever order a union's arguments come in;
/// [`UnionFind::union_keep`] keeps a chosen root, for callers whose results
/// are keyed by it.
#[derive(Debug, Clone)]
pub struct UnionFind {
    parent: Vec<usize>,
}

impl UnionFind {
    /// `n` singleton sets, `{0}` to `{n - 1}`.
    pub fn new(n: usize) -> UnionFind {
        UnionFind {
            parent: (0..n).collect(),
        }
    }

    /// The root of the set holding `x`.
    pub fn find(&mut self, mut x: usize) -> usize {
        while self.parent[x] != x {
            self.parent[x] = self.parent[self.parent[x]];
            x = self.parent[x];
        }
        x
    }

    /// Joins the sets of `a` and `b`, the smaller root becoming the root of
    /// the union; returns whether they were apart.
    pub fn union(&mut self, a: usize, b: usize) -> bool {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra == rb {
            return false;
        }
        self.parent[ra.max(rb)] = ra.min(rb);
        true
    }

    /// Joins the sets of `keep` and `other`, the root of `keep`'s set
    /// staying the root; returns whether they were apart.
    pub fn union_keep(&mut self, keep: usize, other: usize) -> bool {
        let (rk, ro) = (self.find(keep), self.find(other));
        if rk == ro {
            return false;
        }
        self.parent[ro] = rk;
        true
    }
}

/// A spanning forest found breadth-first, from [`bfs_forest`].
#[derive(Debug, Clone, PartialEq)]
pub struct Forest {
    /// The tree of each vertex, an index into `roots`.
    pub tree_of: Vec<usize>,
    /// The root of each tree, in the order the trees were grown.
    pub roots: Vec<usize>,
    /// Per vertex, its path from the root as (edge, sign): sign −1 where
    /// the path crosses the edge from its first end to its second, +1 the
    /// other way. For voltage sources (first end pos) the potential of a
    /// vertex is its root's plus Σ sign·value.
    pub path: Vec<Vec<(usize, f64)>>,
    /// The tree edges, parents before children: (edge, child, parent,
    /// child is the edge's first end).
    pub edges: Vec<(usize, usize, usize, bool)>,
}

/// The breadth-first spanning forest of the graph on vertices `0..nv` with
/// edge `k` joining `ends[k]`: a tree is grown from each of `roots` in turn
/// that no earlier tree reached (the others are passed over). Vertices no
/// root reaches belong to no tree (`tree_of` is `usize::MAX`).
pub fn bfs_forest(
    nv: usize,
    ends: &[(usize, usize)],
    roots: impl IntoIterator<Item = usize>,
) -> Forest {
    // Per vertex: (other end, edge, this end is the first).
    let mut adj: Vec<Vec<(usize, usize, bool)>> = vec![Vec::new(); nv];
    for (k, &(a, b)) in ends.iter().enumerate() {
        adj[a].push((b, k, true));
        adj[b].push((a, k, false));
    }
    let mut f = Forest {
        tree_of: vec![usize::MAX; nv],
        roots: Vec::new(),
        path: vec![Vec::new(); nv],
        edges: Vec::new(),
    };
    let mut queue = std::collections::VecDeque::new();
    for r in roots {
        if f.tree_of[r] != usize::MAX {
            continue;
        }
        let t = f.roots.len();
        f.roots.push(r);
        f.tree_of[r] = t;
        queue.push_back(r);
        while let Some(u) = queue.pop_front() {
            for &(v, k, u_first) in &adj[u] {
                if f.tree_of[v] != usize::MAX {
                    continue;
                }
                f.tree_of[v] = t;
                let mut p = f.path[u].clone();
                p.push((k, if u_first { -1.0 } else { 1.0 }));
                f.path[v] = p;
                f.edges.push((k, v, u, !u_first));
                queue.push_back(v);
            }
        }
    }
    f
}

/// The biconnected blocks of a multigraph, from [`blocks`].
#[derive(Debug, Clone, PartialEq)]
pub struct Blocks {
    /// The block of each edge, numbered `0..count` in the order the search
    /// closes them. Two edges lie on a common cycle iff their blocks are
    /// equal; a self-loop is a block of its own.
    pub of_edge: Vec<usize>,
    /// The number of blocks.
    pub count: usize,
    /// The depth-first discovery time of each vertex: 0 for the first root,
    /// counting up in the order the search reaches the vertices.
    pub disc: Vec<usize>,
}

/// Biconnected blocks (2-connected components) of the multigraph on
/// vertices `0..nv` with edge `k` joining `ends[k]`, by an iterative
/// Hopcroft–Tarjan search. The search starts from `first_roots` in order,
/// then from every vertex not reached yet in index order; the roots decide
/// [`Blocks::disc`] and the block numbering, not which edges share a block.
pub fn blocks(nv: usize, ends: &[(usize, usize)], first_roots: &[usize]) -> Blocks {
    // Compressed adjacency: the neighbours of u are adj[start[u]..start[u + 1]]
    // as (other end, edge), in edge order; a self-loop is listed once.
    let mut start = vec![0usize; nv + 1];
    for &(u, v) in ends {
        start[u + 1] += 1;
        if u != v {
            start[v + 1] += 1;
        }
    }
    for i in 0..nv {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut adj = vec![(0usize, 0usize); start[nv]];
    for (k, &(u, v)) in ends.iter().enumerate() {
        adj[fill[u]] = (v, k);
        fill[u] += 1;
        if u != v {
            adj[fill[v]] = (u, k);
            fill[v] += 1;
        }
    }
    const NONE: usize = usize::MAX;
    let mut disc = vec![NONE; nv];
    let mut low = vec![0usize; nv];
    let mut of_edge = vec![NONE; ends.len()];
    let mut count = 0usize;
    let mut time = 0usize;
    let mut estack: Vec<usize> = Vec::new();
    // Stack frames: (vertex, edge to its parent, next adjacency position).
    let mut stack: Vec<(usize, usize, usize)> = Vec::new();
    for root in first_roots.iter().copied().chain(0..nv) {
        if disc[root] != NONE {
            continue;
        }
        disc[root] = time;
        low[root] = time;
        time += 1;
        stack.push((root, NONE, start[root]));
        while let Some(&mut (u, pe, ref mut pos)) = stack.last_mut() {
            if *pos < start[u + 1] {
                let (w, k) = adj[*pos];
                *pos += 1;
                if k == pe {
                    continue;
                }
                if w == u {
                    of_edge[k] = count;
                    count += 1;
                } else if disc[w] == NONE {
                    estack.push(k);
                    disc[w] = time;
                    low[w] = time;
                    time += 1;
                    stack.push((w, k, start[w]));
                } else if disc[w] < disc[u] {
                    estack.push(k);
                    low[u] = low[u].min(disc[w]);
                }
            } else {
                stack.pop();
                if let Some(&(p, _, _)) = stack.last() {
                    low[p] = low[p].min(low[u]);
                    if low[u] >= disc[p] {
                        // The block closed by the tree edge pe.
                        while let Some(k) = estack.pop() {
                            of_edge[k] = count;
                            if k == pe {
                                break;
                            }
                        }
                        count += 1;
                    }
                }
            }
        }
    }
    Blocks {
        of_edge,
        count,
        disc,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unions_join_and_report() {
        let mut u = UnionFind::new(5);
        assert!(u.union(3, 1));
        assert!(u.union(1, 4));
        assert!(!u.union(4, 3));
        assert_eq!(u.find(4), 1);
        assert_ne!(u.find(0), u.find(2));
    }

    #[test]
    fn union_keep_keeps_the_chosen_root() {
        let mut u = UnionFind::new(4);
        assert!(u.union_keep(3, 0));
        assert_eq!(u.find(0), 3);
        assert!(u.union_keep(1, 0));
        assert_eq!(u.find(3), 1);
        assert!(!u.union_keep(0, 1));
        assert_eq!(u.find(2), 2);
    }

    #[test]
    fn forest_paths_carry_signed_edges() {
        // e0 = (0, 1), e1 = (1, 2), e2 = (4, 3); trees grown from 2, then 3.
        let ends = [(0, 1), (1, 2), (4, 3)];
        let f = bfs_forest(5, &ends, [2, 0, 1, 3, 4]);
        assert_eq!(f.roots, vec![2, 3]);
        assert_eq!(f.tree_of, vec![0, 0, 0, 1, 1]);
        // From 2 to 1 against e1 (+), then to 0 against e0 (+).
        assert_eq!(f.path[0], vec![(1, 1.0), (0, 1.0)]);
        // From 3 to 4 crosses e2 from its second end to its first.
        assert_eq!(f.path[4], vec![(2, 1.0)]);
        assert_eq!(
            f.edges,
            vec![(1, 1, 2, true), (0, 0, 1, true), (2, 4, 3, true)]
        );
        let g = bfs_forest(3, &[(0, 1)], [0]);
        assert_eq!(g.path[1], vec![(0, -1.0)]);
        assert_eq!(g.edges, vec![(0, 1, 0, false)]);
        assert_eq!(g.tree_of[2], usize::MAX);
    }

    #[test]
    fn blocks_split_at_articulation_vertices() {
        // Triangle 0-1-2, a bridge 2-3, a self-loop at 3, a 2-cycle 3-4.
        let ends = [(0, 1), (1, 2), (2, 0), (2, 3), (3, 3), (3, 4), (4, 3)];
        let b = blocks(5, &ends, &[]);
        let e = &b.of_edge;
        assert_eq!(b.count, 4);
        assert!(e[0] == e[1] && e[1] == e[2]);
        assert!(e[3] != e[0] && e[3] != e[4] && e[3] != e[5]);
        assert!(e[4] != e[5] && e[5] == e[6]);
        assert_eq!(b.disc, vec![0, 1, 2, 3, 4]);
    }

    #[test]
    fn first_roots_set_the_discovery_order_only() {
        let ends = [(0, 1), (1, 2), (2, 0), (2, 3)];
        let a = blocks(4, &ends, &[]);
        let b = blocks(4, &ends, &[3]);
        assert_eq!(b.disc[3], 0);
        let same = |x: &Blocks, i: usize, j: usize| x.of_edge[i] == x.of_edge[j];
        for i in 0..4 {
            for j in 0..4 {
                assert_eq!(same(&a, i, j), same(&b, i, j));
            }
        }
    }
}
