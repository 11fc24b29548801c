//! `--certify` for `op` and `dc sweep`: the duality certificates of
//! `sncircuit_analysis::certify` (docs/theory.md, "Certificates").

use sncircuit_analysis::certify::{Certifier, FlowBounds, NoCertificate, OpCertificate, Scratch};
use sncircuit_model::Circuit;
use sncircuit_solve::sweep::SweepPoint;
use std::fmt::Write as _;

/// The certificate of an operating point, or why there is none.
pub fn op(c: &Circuit, potentials: &[f64]) -> Result<OpCertificate, NoCertificate> {
    Certifier::new(c)?.op(potentials)
}

/// Text for `op --certify`.
pub fn op_text(c: &Circuit, r: &Result<OpCertificate, NoCertificate>) -> String {
    let mut s = String::new();
    match r {
        Err(e) => {
            let _ = writeln!(s, "\nno certificate: {e}");
        }
        Ok(k) => {
            let _ = writeln!(
                s,
                "\ncertificate (cocontent duality, rounding bounded):\n  primal P(y) ≤ {:.15e}\n  dual   D(μ) ≥ {:.15e}\n  gap P(y) − D(μ) ≤ {:.3e}{}\n  min P ∈ [{:.15e}, {:.15e}]",
                k.primal,
                k.dual,
                k.gap,
                if k.primal.abs() > 0.0 {
                    format!(" (relative {:.2e})", k.gap / k.primal.abs())
                } else {
                    String::new()
                },
                k.lower,
                k.upper
            );
            let _ = writeln!(
                s,
                "  KCL-exact flows differ from ψ(v) by at most {:.2e} A on the spanning forest",
                k.kcl_correction
            );
            let worst = |v: &[Option<f64>]| {
                v.iter()
                    .enumerate()
                    .filter_map(|(i, b)| b.map(|b| (i, b)))
                    .max_by(|a, b| a.1.total_cmp(&b.1))
            };
            let nt = k.tension_error.iter().flatten().count();
            if let Some((i, b)) = worst(&k.tension_error) {
                let _ = writeln!(
                    s,
                    "  tensions of the {nt} edge(s) with a positive slope bound are within {b:.2e} V of the exact ones (worst {})",
                    c.edges[i].name
                );
            }
            let nf = k.flow_error.iter().flatten().count();
            if let Some((i, b)) = worst(&k.flow_error) {
                let _ = writeln!(
                    s,
                    "  flows of the {nf} edge(s) with a bounded slope are within {b:.2e} A of the exact ones (worst {})",
                    c.edges[i].name
                );
            }
        }
    }
    s
}

/// JSON for `op --certify`.
pub fn op_json(c: &Circuit, r: &Result<OpCertificate, NoCertificate>) -> serde_json::Value {
    match r {
        Err(e) => {
            serde_json::json!({ "available": false, "edge": e.edge, "reason": e.to_string() })
        }
        Ok(k) => serde_json::json!({
            "available": true,
            "primal_upper": k.primal,
            "dual_lower": k.dual,
            "gap_upper": k.gap,
            "min_cocontent_interval": [k.lower, k.upper],
            "kcl_correction": k.kcl_correction,
            "edges": c.edges.iter().enumerate().map(|(i, e)| serde_json::json!({
                "name": e.name,
                "kcl_exact_flow": k.flows[i],
                "tension_error": k.tension_error[i],
                "flow_error": k.flow_error[i],
            })).collect::<Vec<_>>(),
        }),
    }
}

/// Bounds on μ̄ at every sweep point. `offset` is where the potentials of
/// all nodes start in each point's `recorded` values.
pub fn sweep(
    c: &Circuit,
    src: usize,
    points: &[SweepPoint],
    offset: usize,
) -> Result<Vec<FlowBounds>, NoCertificate> {
    let started = std::time::Instant::now();
    let cpu0 = user_cpu_seconds();
    let cert = Certifier::new(c)?;
    let mut scratch = Scratch::new();
    let n = c.nodes.len();
    let y = |i: usize| &points[i].recorded[offset..offset + n];
    let mut out = Vec::with_capacity(points.len());
    let mut t = vec![0.0; n];
    for i in 0..points.len() {
        // The tangent dy/dζ from the neighbours on the same branch (central
        // when both exist): only the width depends on it.
        let same = |j: usize| points[j].branch == points[i].branch;
        let prev = (i > 0 && same(i - 1)).then(|| i - 1);
        let next = (i + 1 < points.len() && same(i + 1)).then_some(i + 1);
        // At an end, the one-sided three-point formula (second order like
        // the central secant) when the branch has two more points.
        let (prev2, next2) = (
            prev.and_then(|a| (a > 0 && same(a - 1)).then(|| a - 1)),
            next.and_then(|b| (b + 1 < points.len() && same(b + 1)).then_some(b + 1)),
        );
        let three = match (prev, next, prev2, next2) {
            (None, Some(b), _, Some(c)) => Some((i, b, c)),
            (Some(a), None, Some(a2), _) => Some((i, a, a2)),
            _ => None,
        };
        let three = three.filter(|&(p0, p1, p2)| {
            let (x0, x1, x2) = (points[p0].value, points[p1].value, points[p2].value);
            x0 != x1 && x1 != x2 && x0 != x2
        });
        if let Some((p0, p1, p2)) = three {
            // f'(x0) from the Lagrange interpolant through x0, x1, x2.
            let (x0, x1, x2) = (points[p0].value, points[p1].value, points[p2].value);
            let c0 = (2.0 * x0 - x1 - x2) / ((x0 - x1) * (x0 - x2));
            let c1 = (x0 - x2) / ((x1 - x0) * (x1 - x2));
            let c2 = (x0 - x1) / ((x2 - x0) * (x2 - x1));
            for (k, tk) in t.iter_mut().enumerate() {
                *tk = c0 * y(p0)[k] + c1 * y(p1)[k] + c2 * y(p2)[k];
            }
        } else {
            let (a, b) = match (prev, next) {
                (Some(a), Some(b)) => (a, b),
                (Some(a), None) => (a, i),
                (None, Some(b)) => (i, b),
                (None, None) => (i, i),
            };
            let dz = points[b].value - points[a].value;
            for (k, tk) in t.iter_mut().enumerate() {
                *tk = if dz != 0.0 {
                    (y(b)[k] - y(a)[k]) / dz
                } else {
                    0.0
                };
            }
        }
        let r = cert
            .sweep_point_with(&mut scratch, src, points[i].value, y(i), &t)
            .map_err(|e| NoCertificate {
                edge: e.edge,
                reason: format!("{} (at zeta = {})", e.reason, points[i].value),
            })?;
        out.push(r);
    }
    log::debug!(
        "certificate: {} points in {:.3} s wall{}",
        points.len(),
        started.elapsed().as_secs_f64(),
        match (cpu0, user_cpu_seconds()) {
            (Some(a), Some(b)) => format!(", {:.2} s user CPU", b - a),
            _ => String::new(),
        }
    );
    Ok(out)
}

/// The process's user CPU time so far (Linux: /proc/self/stat, in the
/// kernel's fixed 100 ticks per second), for the debug log only.
fn user_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The fields after the command name (which may hold spaces) in
    // parentheses: state is the first, utime the 12th.
    let rest = &stat[stat.rfind(')')? + 1..];
    let ticks: f64 = rest.split_whitespace().nth(11)?.parse().ok()?;
    Some(ticks / 100.0)
}

/// Relative widths (hi − lo)/|μ| of the points with μ ≠ 0: (median, max).
pub fn widths(points: &[SweepPoint], b: &[FlowBounds]) -> (f64, f64) {
    let mut w: Vec<f64> = points
        .iter()
        .zip(b)
        .filter(|(p, _)| p.response != 0.0)
        .map(|(p, b)| (b.hi - b.lo) / p.response.abs())
        .collect();
    if w.is_empty() {
        return (0.0, 0.0);
    }
    w.sort_by(f64::total_cmp);
    (w[w.len() / 2], w[w.len() - 1])
}
