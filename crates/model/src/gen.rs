//! Deterministic netlist generators: the paper's examples (reconstructed;
//! see `docs/paper.md`), random graphs and grids for tests and benchmarks.
//! The same arguments always give the same bytes.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashSet;
use std::fmt::Write as _;
use std::io::{self, Write};

/// Example 1 of the paper: six nodes, a strictly positive spanning tree
/// e1–e5 (ψ = ζ) and dead-zone edges e6–e9 (ψ = sgn(ζ)·max(|ζ|−1, 0)),
/// x(0) = [3, 1, −3, −1, 0, −2]. With `e1_deadzone`, e1 becomes a dead zone
/// too and the strictly positive subgraph splits into {v1, v6} and
/// {v2, v3, v4, v5}.
pub fn paper_example1(e1_deadzone: bool) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Paper Example 1: six-node positive network{}",
        if e1_deadzone {
            " (e1 a dead zone: two clusters)"
        } else {
            " (agreement)"
        }
    );
    s.push_str(
        "* Chen, Zelazo, Wang, Shen: Convergence analysis of signed nonlinear networks, Example 1.\n\
         * Spanning tree e1..e5 (strictly positive), dead-zone edges e6..e9.\n\
         * The figure is not available: the topology is reconstructed in docs/paper.md.\n\
         * Every node is a 1 F grounded capacitor (single integrators).\n\
         .model lin linear(w=1)\n\
         .model dz deadzone(w=1 d=1)\n",
    );
    let e1 = if e1_deadzone { "dz" } else { "lin" };
    let _ = writeln!(s, "Re1 v1 v2 {e1}");
    s.push_str(
        "Re2 v2 v3 lin\n\
         Re3 v3 v4 lin\n\
         Re4 v4 v5 lin\n\
         Re5 v1 v6 lin\n",
    );
    for (name, a, b) in EXAMPLE1_DEADZONE_EDGES {
        let _ = writeln!(s, "R{name} {a} {b} dz");
    }
    s.push_str(
        ".ic V(v1)=3 V(v2)=1 V(v3)=-3 V(v4)=-1 V(v5)=0 V(v6)=-2\n\
         .options reltol=1e-6 abstol=1e-12 vntol=1e-9\n\
         .tran 0.05 60\n\
         .end\n",
    );
    s
}

/// The dead-zone edges e6–e9 of Example 1 (reconstruction, docs/paper.md):
/// of the 210 ways to place four edges on the node pairs the tree leaves
/// free, this one reproduces the paper's cluster distance 0.48 (0.4806).
pub const EXAMPLE1_DEADZONE_EDGES: [(&str, &str, &str); 4] = [
    ("e6", "v1", "v4"),
    ("e7", "v1", "v5"),
    ("e8", "v2", "v4"),
    ("e9", "v3", "v5"),
];

/// The cocontent example: e1 from v1 to v2 (ψ = ζ/2), e2 from v2 to v3
/// (ψ = ζ), and the virtual edge e3 — a 3 V source from v1 to v3.
pub fn paper_cocontent() -> String {
    "Paper cocontent example: two edges and a 3 V source between v1 and v3\n\
     * Example after the cocontent lemma: mu1 = zeta1/2, mu2 = zeta2, zeta3 = 3.\n\
     * Operating point: zeta1 = 2, zeta2 = 1, mu1 = mu2 = 1, cocontent 1.5.\n\
     Re1 v1 v2 2\n\
     Re2 v2 v3 1\n\
     Ve3 v1 v3 DC 3\n\
     .op\n\
     .end\n"
        .to_string()
}

/// Weights and exponents of the section V network (paper, eq. (13) and the
/// text that follows it).
pub const SEC5_W: [f64; 13] = [
    3.0, 2.0, 4.0, 1.0, 2.0, 1.0, 3.0, 2.0, 2.0, 1.0, 1.0, 1.0, 2.0,
];
pub const SEC5_ALPHA: [f64; 13] = [
    0.4, 0.5, 0.2, 0.8, 0.4, 0.4, 0.5, 0.5, 0.5, 0.6, 0.8, 0.2, 0.5,
];
pub const SEC5_X0: [f64; 11] = [
    20.0, 4.0, -14.0, -22.0, 3.0, 8.0, 15.0, 13.0, 6.0, 1.0, -12.0,
];
/// Edge endpoints e1..e13 (reconstruction, docs/paper.md): e1–e3 are the
/// v1–v4 path; {v1,v5,v6,v7}, {v3,v8,v9,v10} and {v4,v11} hang off it.
pub const SEC5_EDGES: [(&str, &str); 13] = [
    ("v1", "v2"),
    ("v2", "v3"),
    ("v3", "v4"),
    ("v1", "v5"),
    ("v5", "v6"),
    ("v6", "v7"),
    ("v7", "v1"),
    ("v1", "v6"),
    ("v3", "v8"),
    ("v8", "v9"),
    ("v9", "v10"),
    ("v10", "v3"),
    ("v4", "v11"),
];

/// The section V network: 11 single integrators, 13 strictly positive
/// finite-time edges w_k·sgn(ζ)|ζ|^α_k, x(0) from the paper.
pub fn paper_sec5() -> String {
    let mut s = String::new();
    s.push_str(
        "Paper section V: 11 nodes, 13 finite-time (power-law) edges\n\
         * Chen, Zelazo, Wang, Shen, section V. mu_k = w_k*sgn(zeta_k)*|zeta_k|^alpha_k.\n\
         * e1..e3 form the v1-v4 path; the figure is not available, see docs/paper.md.\n\
         * The attacker's edge e14 (v1-v4) is not part of this network.\n\
         .model fte power(w=1 alpha=0.5)\n",
    );
    for k in 0..13 {
        let (a, b) = SEC5_EDGES[k];
        let _ = writeln!(
            s,
            "Re{} {a} {b} fte w={} alpha={}",
            k + 1,
            SEC5_W[k],
            SEC5_ALPHA[k]
        );
    }
    let ics: Vec<String> = SEC5_X0
        .iter()
        .enumerate()
        .map(|(i, x)| format!("V(v{})={x}", i + 1))
        .collect();
    let _ = writeln!(s, ".ic {}", ics[..6].join(" "));
    let _ = writeln!(s, "+ {}", ics[6..].join(" "));
    s.push_str(".options reltol=1e-6 abstol=1e-12 vntol=1e-9\n.tran 0.01 40\n.end\n");
    s
}

/// Edge families the random generators can draw from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GenFamily {
    Linear,
    Power,
    DeadZone,
    Tanh,
    Chua,
    Tunnel,
    Josephson,
}

impl GenFamily {
    pub fn parse(s: &str) -> Option<GenFamily> {
        Some(match s.to_ascii_lowercase().as_str() {
            "linear" | "lin" => GenFamily::Linear,
            "power" | "pow" => GenFamily::Power,
            "deadzone" | "dz" => GenFamily::DeadZone,
            "tanh" => GenFamily::Tanh,
            "chua" => GenFamily::Chua,
            "tunnel" => GenFamily::Tunnel,
            "josephson" | "jj" => GenFamily::Josephson,
            _ => return None,
        })
    }
    pub const ALL: &'static str = "linear, power, deadzone, tanh, chua, tunnel, josephson";
}

/// Parameters shared by the random and grid generators.
#[derive(Debug, Clone)]
pub struct GenSpec {
    pub seed: u64,
    pub families: Vec<GenFamily>,
    /// Probability that an edge's gain is negated.
    pub negative_fraction: f64,
    /// Number of DC voltage sources from random nodes to ground.
    pub sources: usize,
    /// Write `.ic` with random potentials in [−10, 10] and a `.tran`.
    pub ic: bool,
}

impl Default for GenSpec {
    fn default() -> GenSpec {
        GenSpec {
            seed: 1,
            families: vec![GenFamily::Power],
            negative_fraction: 0.0,
            sources: 0,
            ic: true,
        }
    }
}

fn r4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

struct Writer<'a, W: Write + ?Sized> {
    out: &'a mut W,
    rng: ChaCha8Rng,
    spec: &'a GenSpec,
    line: String,
    k: usize,
}

impl<'a, W: Write + ?Sized> Writer<'a, W> {
    fn header(&mut self, title: &str) -> io::Result<()> {
        writeln!(self.out, "{title}")?;
        writeln!(
            self.out,
            "* generated by sncircuit gen (seed {}); deterministic",
            self.spec.seed
        )?;
        for f in dedup(&self.spec.families) {
            let card = match f {
                GenFamily::Linear => ".model lin linear(w=1)",
                GenFamily::Power => ".model pw power(w=1 alpha=0.5)",
                GenFamily::DeadZone => ".model dz deadzone(w=1 d=0.5)",
                GenFamily::Tanh => ".model th tanh(is=1 vs=1)",
                GenFamily::Chua => ".model ch chua(ga=1 gb=0.5 bp=1)",
                GenFamily::Tunnel => ".model td tunnel(ip=1 vp=0.5 is=1e-3 vt=0.3)",
                GenFamily::Josephson => ".model jj josephson(ic=1 phi=1)",
            };
            writeln!(self.out, "{card}")?;
        }
        Ok(())
    }

    fn edge(&mut self, a: &str, b: &str) -> io::Result<()> {
        self.k += 1;
        let fam = self.spec.families[self.rng.random_range(0..self.spec.families.len())];
        let neg = self.spec.negative_fraction > 0.0
            && self.rng.random::<f64>() < self.spec.negative_fraction;
        let sg = if neg { -1.0 } else { 1.0 };
        self.line.clear();
        let k = self.k;
        let rng = &mut self.rng;
        let _ = match fam {
            GenFamily::Linear => {
                let w = r4(rng.random_range(0.5..2.0)) * sg;
                write!(self.line, "R{k} {a} {b} lin w={w}")
            }
            GenFamily::Power => {
                let w = r4(rng.random_range(0.5..3.0)) * sg;
                let al = r4(rng.random_range(0.2..0.9));
                write!(self.line, "R{k} {a} {b} pw w={w} alpha={al}")
            }
            GenFamily::DeadZone => {
                let w = r4(rng.random_range(0.5..2.0)) * sg;
                let d = r4(rng.random_range(0.0..1.0));
                write!(self.line, "R{k} {a} {b} dz w={w} d={d}")
            }
            GenFamily::Tanh => {
                let is = r4(rng.random_range(0.5..2.0)) * sg;
                let vs = r4(rng.random_range(0.5..2.0));
                write!(self.line, "R{k} {a} {b} th is={is} vs={vs}")
            }
            GenFamily::Chua => {
                let ga = r4(rng.random_range(0.5..2.0)) * sg;
                let gb = r4(rng.random_range(0.1..1.0)) * sg;
                write!(self.line, "R{k} {a} {b} ch ga={ga} gb={gb}")
            }
            GenFamily::Tunnel => write!(self.line, "R{k} {a} {b} td"),
            GenFamily::Josephson => {
                let ic = r4(rng.random_range(0.5..2.0)) * sg;
                write!(self.line, "R{k} {a} {b} jj ic={ic}")
            }
        };
        writeln!(self.out, "{}", self.line)
    }

    fn trailer(&mut self, names: &dyn Fn(usize) -> String, n: usize) -> io::Result<()> {
        // Distinct nodes: two grounded sources on one node would form a loop.
        let mut used = HashSet::new();
        for s in 0..self.spec.sources.min(n) {
            let mut node = self.rng.random_range(0..n);
            while !used.insert(node) {
                node = self.rng.random_range(0..n);
            }
            let v = r4(self.rng.random_range(-10.0..10.0));
            writeln!(self.out, "Vs{} {} 0 DC {v}", s + 1, names(node))?;
        }
        if self.spec.ic {
            let mut line = String::from(".ic");
            for i in 0..n {
                let v = r4(self.rng.random_range(-10.0..10.0));
                let _ = write!(line, " V({})={v}", names(i));
                if (i + 1) % 8 == 0 || i + 1 == n {
                    writeln!(self.out, "{line}")?;
                    line.clear();
                    line.push('+');
                }
            }
            writeln!(self.out, ".tran 0.1 10")?;
        }
        writeln!(self.out, ".end")
    }
}

fn dedup(f: &[GenFamily]) -> Vec<GenFamily> {
    let mut out: Vec<GenFamily> = Vec::new();
    for x in f {
        if !out.contains(x) {
            out.push(*x);
        }
    }
    out
}

/// The number of edges `random` writes for `nodes` and `avg_degree`:
/// N·D/2 rounded, at least N − 1 (a spanning tree), at most N(N − 1)/2.
pub fn random_edge_count(nodes: usize, avg_degree: f64) -> usize {
    let n = nodes.max(1);
    let target = (n as f64 * avg_degree / 2.0).round();
    let max_edges = n as f64 * (n as f64 - 1.0) / 2.0;
    (target.min(max_edges) as usize).max(n - 1)
}

/// Bytes `random` holds while it writes a graph: the parent of every node
/// (4 bytes each) and a hash set of the extra, non-tree edges (a swiss-table
/// of u64 keys, 9 bytes per bucket, buckets a power of two ≥ 8/7 of the
/// entries). The text itself is streamed.
pub fn random_memory(nodes: usize, avg_degree: f64) -> u64 {
    let n = nodes.max(1) as u64;
    let extra = random_edge_count(nodes, avg_degree) as u64 - (n - 1);
    let buckets = if extra == 0 {
        0
    } else {
        (extra * 8 / 7 + 1).next_power_of_two().max(4)
    };
    4 * n + 9 * buckets
}

/// The most memory [`random`] may use ([`random_memory`]); larger requests
/// are refused before anything is allocated.
pub const RANDOM_MEMORY_LIMIT: u64 = 2 << 30;

/// A connected random graph: a uniform random recursive tree (node i joins a
/// uniformly chosen earlier node) plus uniformly random extra edges until the
/// average degree is `avg_degree`. Nodes are `n1..nN`.
///
/// Written in two passes over the same random stream, so that memory is
/// [`random_memory`] (the parents and the set of extra edges), not the edge
/// list: the first pass draws the tree and the extra edges and keeps the set
/// of accepted extras; the second replays the extra draws from a copy of
/// the generator and writes each one the first time it appears (removing it
/// from the set). The bytes are those of the one-pass version that stored
/// every edge: structural draws first, then the edge parameters.
pub fn random<W: Write + ?Sized>(
    nodes: usize,
    avg_degree: f64,
    spec: &GenSpec,
    out: &mut W,
) -> io::Result<()> {
    let n = nodes.max(1);
    let m_target = random_edge_count(n, avg_degree);
    let mem = random_memory(n, avg_degree);
    if mem > RANDOM_MEMORY_LIMIT {
        return Err(io::Error::new(
            io::ErrorKind::OutOfMemory,
            format!(
                "a random graph with {n} nodes and {m_target} edges needs about {:.1} GiB of memory (limit {} GiB)",
                mem as f64 / (1u64 << 30) as f64,
                RANDOM_MEMORY_LIMIT >> 30
            ),
        ));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    // Pass 1: the tree (parent[i] < i) and the set of extra edges.
    let mut parent: Vec<u32> = Vec::with_capacity(n);
    parent.push(0);
    for i in 1..n {
        parent.push(rng.random_range(0..i) as u32);
    }
    let extra = m_target - (n - 1);
    let replay = rng.clone();
    let key = |a: u32, b: u32| ((a as u64) << 32) | b as u64;
    let mut extras: HashSet<u64> = HashSet::with_capacity(extra);
    while extras.len() < extra {
        let a = rng.random_range(0..n) as u32;
        let b = rng.random_range(0..n) as u32;
        if a == b {
            continue;
        }
        let (lo, hi) = (a.min(b), a.max(b));
        if parent[hi as usize] != lo {
            extras.insert(key(lo, hi));
        }
    }
    let mut w = Writer {
        out,
        rng,
        spec,
        line: String::with_capacity(80),
        k: 0,
    };
    w.header(&format!(
        "random graph: {n} nodes, average degree {avg_degree}, seed {}",
        spec.seed
    ))?;
    for (i, p) in parent.iter().enumerate().skip(1) {
        w.edge(&format!("n{}", p + 1), &format!("n{}", i + 1))?;
    }
    drop(parent);
    // Pass 2: the extra draws again, in order.
    let mut rng = replay;
    while !extras.is_empty() {
        let a = rng.random_range(0..n) as u32;
        let b = rng.random_range(0..n) as u32;
        if a == b {
            continue;
        }
        let (lo, hi) = (a.min(b), a.max(b));
        if extras.remove(&key(lo, hi)) {
            w.edge(&format!("n{}", lo + 1), &format!("n{}", hi + 1))?;
        }
    }
    w.trailer(&|i| format!("n{}", i + 1), n)
}

/// An R×C grid graph; nodes `n<r>_<c>` (1-based).
pub fn grid<W: Write + ?Sized>(
    rows: usize,
    cols: usize,
    spec: &GenSpec,
    out: &mut W,
) -> io::Result<()> {
    let (rows, cols) = (rows.max(1), cols.max(1));
    let mut w = Writer {
        out,
        rng: ChaCha8Rng::seed_from_u64(spec.seed),
        spec,
        line: String::with_capacity(80),
        k: 0,
    };
    w.header(&format!("grid graph: {rows} x {cols}, seed {}", spec.seed))?;
    let name = |r: usize, c: usize| format!("n{}_{}", r + 1, c + 1);
    for r in 0..rows {
        for c in 0..cols {
            if c + 1 < cols {
                w.edge(&name(r, c), &name(r, c + 1))?;
            }
            if r + 1 < rows {
                w.edge(&name(r, c), &name(r + 1, c))?;
            }
        }
    }
    w.trailer(&|i| name(i / cols, i % cols), rows * cols)
}
