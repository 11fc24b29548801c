//! Graph utilities shared by the solver modules.

/// Disjoint sets with path halving and union by index (the smaller root
/// wins, so results do not depend on the order of unions' arguments).
#[derive(Debug, Clone)]
pub struct UnionFind {
    parent: Vec<usize>,
}

impl UnionFind {
    pub fn new(n: usize) -> UnionFind {
        UnionFind {
            parent: (0..n).collect(),
        }
    }

    pub fn find(&mut self, mut x: usize) -> usize {
        while self.parent[x] != x {
            self.parent[x] = self.parent[self.parent[x]];
            x = self.parent[x];
        }
        x
    }

    /// Joins the sets of `a` and `b`; returns whether they were apart.
    pub fn union(&mut self, a: usize, b: usize) -> bool {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra == rb {
            return false;
        }
        self.parent[ra.max(rb)] = ra.min(rb);
        true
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
}
