//! Independent oracles the tests compare the solver with: dense nalgebra
//! linear algebra on the weighted Laplacian of random networks, and the
//! closed form of power-law edges in series. One copy for the whole
//! workspace: the binary's end-to-end tests include this file from
//! `tests/common`.

use nalgebra::{DMatrix, DVector};
use rand::RngExt;
use std::ops::Range;

/// The section V network's v1–v4 path: e1, e2, e3 in series with
/// (w, α) = (3, 0.4), (2, 0.5), (4, 0.2). The rest of the network hangs off
/// single nodes of the path and carries no DC current.
pub const SEC5_PATH: [(f64, f64); 3] = [(3.0, 0.4), (2.0, 0.5), (4.0, 0.2)];

/// A random connected network on `n` nodes as edges (a, b, weight): a
/// random tree (node k joins one of 0..k), then `extra` random pairs, those
/// with a == b skipped; every weight drawn from `weights`.
pub fn random_network(
    rng: &mut impl RngExt,
    n: usize,
    extra: usize,
    weights: Range<f64>,
) -> Vec<(usize, usize, f64)> {
    let mut edges = Vec::new();
    for k in 1..n {
        let j = rng.random_range(0..k);
        edges.push((j, k, rng.random_range(weights.clone())));
    }
    for _ in 0..extra {
        let a = rng.random_range(0..n);
        let b = rng.random_range(0..n);
        if a != b {
            edges.push((a, b, rng.random_range(weights.clone())));
        }
    }
    edges
}

/// The weighted Laplacian L = E·diag(g)·Eᵀ of a network on `n` nodes with
/// edges (a, b, conductance g).
pub fn laplacian(n: usize, edges: &[(usize, usize, f64)]) -> DMatrix<f64> {
    let mut l = DMatrix::<f64>::zeros(n, n);
    for &(a, b, g) in edges {
        l[(a, a)] += g;
        l[(b, b)] += g;
        l[(a, b)] -= g;
        l[(b, a)] -= g;
    }
    l
}

/// Effective resistance (e_p − e_q)ᵀ L⁺ (e_p − e_q) between nodes p and q of
/// a linear network with edges (a, b, conductance), from the dense
/// Moore–Penrose pseudoinverse of its Laplacian.
pub fn effective_resistance(n: usize, edges: &[(usize, usize, f64)], p: usize, q: usize) -> f64 {
    let pinv = laplacian(n, edges).pseudo_inverse(1e-10).unwrap();
    let mut e = DVector::<f64>::zeros(n);
    e[p] = 1.0;
    e[q] = -1.0;
    (e.transpose() * pinv * e)[(0, 0)]
}

/// ζ(μ) for power-law edges (w, α) in series: ζ = Σ sgn(μ)(|μ|/w_k)^{1/α_k}.
pub fn series_zeta(mu: f64, edges: &[(f64, f64)]) -> f64 {
    edges
        .iter()
        .map(|&(w, a)| mu.signum() * (mu.abs() / w).powf(1.0 / a))
        .sum()
}

/// μ̄(ζ) for power-law edges in series, by bisection of the increasing
/// ζ(μ) to full precision (0 at ζ = 0).
pub fn series_mu(zeta: f64, edges: &[(f64, f64)]) -> f64 {
    if zeta == 0.0 {
        return 0.0;
    }
    let (mut lo, mut hi) = (-1.0f64, 1.0f64);
    while series_zeta(lo, edges) > zeta {
        lo *= 2.0;
    }
    while series_zeta(hi, edges) < zeta {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid == lo || mid == hi {
            break;
        }
        if series_zeta(mid, edges) < zeta {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}
