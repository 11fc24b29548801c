//! The text report of `sncircuit analyze`.

use crate::edge::{fmt, Method, SignClass, ZeroPiece};
use crate::simulate::{Observation, Outcome};
use crate::theory::Report;
use std::fmt::Write as _;

fn zeros(z: &[ZeroPiece]) -> String {
    if z.len() > 8 {
        let head: Vec<String> = z.iter().take(4).map(|p| p.text()).collect();
        let tail: Vec<String> = z.iter().skip(z.len() - 2).map(|p| p.text()).collect();
        format!(
            "{{{}, … ({} pieces), {}}}",
            head.join(", "),
            z.len(),
            tail.join(", ")
        )
    } else {
        format!(
            "{{{}}}",
            z.iter().map(|p| p.text()).collect::<Vec<_>>().join(", ")
        )
    }
}

fn list(v: &[usize]) -> String {
    if v.len() > 6 && v.windows(2).all(|w| w[1] == w[0] + 1) {
        format!("{}..{}", v[0], v[v.len() - 1])
    } else {
        v.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Renders the report (and the simulation beside it, if run).
pub fn render(file: &str, r: &Report, obs: Option<&Observation>) -> String {
    let mut s = String::new();
    let n = fmt(r.range);
    let _ = writeln!(
        s,
        "analysis of {file}: {} nodes, {} edges, range [-{n}, {n}]",
        r.nodes.len(),
        r.edges.len()
    );
    let _ = writeln!(
        s,
        "\nedges (sign: Definitions 3-5; ISP: Definition 3 ii, ε = inf ψ(ζ)/ζ):"
    );
    for e in &r.edges {
        let p = &e.passivity;
        let isp = if p.input_strictly_passive {
            format!("ISP, ε = {}", fmt(p.epsilon_global))
        } else if p.input_strictly_passive_on_range {
            format!(
                "ISP on the range only, ε = {} (→ 0 beyond)",
                fmt(p.epsilon_on_range)
            )
        } else if p.input_strictly_active {
            format!("input strictly active, ε = {}", fmt(-p.sup_ratio_on_range))
        } else if p.input_strictly_active_on_range {
            format!(
                "input strictly active on the range only, ε = {}",
                fmt(-p.sup_ratio_on_range)
            )
        } else {
            "not ISP".to_string()
        };
        let _ = writeln!(s, "  {:<6} {}->{}  {}", e.name, e.from, e.to, e.function);
        let mut line = format!(
            "         {} ({}), {}, {}",
            e.sign.name(),
            e.sign_method.name(),
            isp,
            if e.monotone {
                "monotone"
            } else {
                "not monotone"
            }
        );
        if p.method == Method::Sampled && e.sign_method == Method::ClosedForm {
            line.push_str(" (ε sampled)");
        }
        let _ = writeln!(s, "{line}");
        let _ = writeln!(
            s,
            "         I_k on the range = {} ({})",
            zeros(&e.zeros),
            e.zeros_method.name()
        );
        match e.sign {
            SignClass::Neither if e.witnesses.len() == 2 => {
                let (a, b) = (e.witnesses[0], e.witnesses[1]);
                let _ = writeln!(
                    s,
                    "         witnesses: ψ({}) = {} (ζψ > 0), ψ({}) = {} (ζψ < 0)",
                    fmt(a.tension),
                    fmt(a.flow),
                    fmt(b.tension),
                    fmt(b.flow)
                );
            }
            SignClass::Positive | SignClass::Negative if !e.witnesses.is_empty() => {
                let _ = writeln!(
                    s,
                    "         not strictly: ψ({}) = 0",
                    fmt(e.witnesses[0].tension)
                );
            }
            _ => {}
        }
    }
    let nw = &r.network;
    let _ = writeln!(s, "\nnetwork (Definition 6): {}", nw.class.name());
    if !nw.paper_form {
        for i in &nw.paper_form_issues {
            let _ = writeln!(s, "  not of the paper's form: {i}");
        }
    }
    let comps: Vec<String> = nw
        .strictly_positive_components
        .iter()
        .map(|c| format!("{{{}}}", c.join(", ")))
        .collect();
    let _ = writeln!(
        s,
        "  G_> (strictly positive edges): {} component{}: {}",
        comps.len(),
        if comps.len() == 1 { "" } else { "s" },
        if comps.len() > 8 {
            format!("{}, …", comps[..8].join(" "))
        } else {
            comps.join(" ")
        }
    );
    if !nw.non_strictly_positive_edges.is_empty() {
        let _ = writeln!(
            s,
            "  non-strictly-positive edges: {}",
            nw.non_strictly_positive_edges.join(", ")
        );
    }
    let _ = writeln!(
        s,
        "  initial state: {}; Σ C·y(0) = {}, Σ C = {}",
        nw.initial_state,
        fmt(nw.initial_charge),
        fmt(nw.total_capacitance)
    );
    let _ = writeln!(s, "\nresults:");
    for p in &r.predictions {
        let _ = writeln!(
            s,
            "  {:<28} {}  {}",
            p.result,
            if p.applies { "applies" } else { "no     " },
            p.detail
        );
    }
    for a in &r.attackers {
        let _ = writeln!(
            s,
            "\nedge {} ({} -> {}, {}):",
            a.edge,
            a.p,
            a.q,
            a.sign.name()
        );
        let _ = writeln!(s, "  ψ̄: {}", a.psi_bar_method);
        if a.exists_by_proposition3 {
            let _ = writeln!(
                s,
                "      exists by Proposition 3 (every other edge strictly increasing and onto)"
            );
        }
        let _ = writeln!(
            s,
            "  cycles through {}: {}",
            a.edge,
            if a.block_edges.len() == 1 {
                "none (a bridge)".to_string()
            } else if a.single_cycle {
                format!("exactly one, through {}", a.block_nodes.join(", "))
            } else {
                format!(
                    "more than one (block of {} edges on {} nodes)",
                    a.block_edges.len(),
                    a.block_nodes.len()
                )
            }
        );
        let _ = writeln!(
            s,
            "  (ψ_{k} + ψ̄)/ζ on the samples: min {} at ζ = {}, max {} at ζ = {}",
            fmt(a.min_ratio),
            fmt(a.at_min),
            fmt(a.max_ratio),
            fmt(a.at_max),
            k = a.edge
        );
        let _ = writeln!(s, "  ψ_{} + ψ̄ is {}", a.edge, a.sum_class);
        let _ = writeln!(
            s,
            "  zero set (|ψ_{k} + ψ̄| ≤ {}): {}",
            fmt(a.zero_tol),
            zeros(&a.zero_set),
            k = a.edge
        );
        if a.sign_changes.is_empty() {
            let _ = writeln!(
                s,
                "  (ψ_{} + ψ̄)·ζ does not change sign on the samples",
                a.edge
            );
        } else {
            let v: Vec<String> = a.sign_changes.iter().take(10).map(|x| fmt(*x)).collect();
            let _ = writeln!(
                s,
                "  (ψ_{} + ψ̄)·ζ changes sign near ζ = {}",
                a.edge,
                v.join(", ")
            );
        }
        let _ = writeln!(
            s,
            "  condition (ψ_{k} + ψ̄)·ζ ≥ 0: {}",
            match (a.holds_on_range, a.witness) {
                (true, None) if a.linear.is_some() => {
                    "holds for every ζ (linear network: closed form)".to_string()
                }
                (true, None) => "holds on the samples".to_string(),
                (true, Some(w)) => format!("holds on the range, FAILS beyond it at ζ = {}", fmt(w)),
                (false, Some(w)) => format!("FAILS at ζ = {}", fmt(w)),
                (false, None) => "fails".to_string(),
            },
            k = a.edge
        );
        if !a.beyond_range.is_empty() {
            let v: Vec<String> = a
                .beyond_range
                .iter()
                .map(|(z, h)| {
                    format!(
                        "{}: {}",
                        fmt(*z),
                        if *h >= -a.zero_tol { "≥ 0" } else { "< 0" }
                    )
                })
                .collect();
            let _ = writeln!(
                s,
                "  probes beyond the range, (ψ_{} + ψ̄)·sgn ζ at {}",
                a.edge,
                v.join(", ")
            );
        }
        if a.range_only {
            let _ = writeln!(
                s,
                "  caveat: sampled on [-{n}, {n}] only; the theorem needs every ζ, and nothing is known between samples or beyond the probes"
            );
        }
        if a.initial_tension.abs() > r.range {
            let _ = writeln!(
                s,
                "  caveat: the initial tension {} lies outside the range",
                fmt(a.initial_tension)
            );
        }
        if let Some(l) = &a.linear {
            let _ = writeln!(
                s,
                "  linear network: r̄ = {}, 1/r̄ = {}, w = {}: |w| < 1/r̄ {} (Algorithm 1 within {:.1e} of ζ/r̄)",
                fmt(l.r_bar),
                fmt(l.inverse_r_bar),
                fmt(l.w),
                if l.passes { "holds" } else { "fails" },
                l.sweep_relative_deviation
            );
        }
        let _ = writeln!(s, "  decided by: {}", a.corollary);
    }
    if let Some(b) = &r.bounds {
        let _ = writeln!(s, "\nCorollary 3, lim y_{} - y_{}:", b.a, b.b);
        match (b.z_min, b.z_max) {
            (Some(lo), Some(hi)) => {
                let _ = writeln!(s, "  in [{}, {}] ({})", fmt(lo), fmt(hi), b.detail);
            }
            _ => {
                let _ = writeln!(s, "  no bound: {}", b.detail);
            }
        }
        if let (Some(lo), Some(hi)) = (b.printed_z_min, b.printed_z_max) {
            if Some(lo) != b.z_min || Some(hi) != b.z_max {
                let _ = writeln!(
                    s,
                    "  the formula as printed gives [{}, {}]{} (erratum: against an edge's orientation use −I^L, not −I^R; docs/theory.md)",
                    fmt(lo),
                    fmt(hi),
                    if lo > hi { ", an empty interval" } else { "" }
                );
            }
        }
    }
    let _ = writeln!(s, "\nverdict: {}", r.verdict.name());
    let _ = writeln!(s, "  {}", r.reason);
    if let Some(h) = &r.failed_hypothesis {
        let _ = writeln!(s, "  failed hypothesis: {h}");
    }
    if let Some(w) = r.witness_zeta {
        let _ = writeln!(
            s,
            "  witness: ζ_{} = {}",
            r.witness_edge.as_deref().unwrap_or("?"),
            fmt(w)
        );
    }
    let _ = writeln!(
        s,
        "  possible cluster counts: {}",
        list(&r.possible_cluster_counts)
    );
    match r.predicted_agreement_value {
        Some(v) => {
            let _ = writeln!(
                s,
                "  predicted agreement value Σ C_i y_i(0) / Σ C_i = {}",
                fmt(v)
            );
        }
        None => {
            let _ = writeln!(
                s,
                "  predicted agreement value: none (agreement not predicted)"
            );
        }
    }
    if let Some(o) = obs {
        let _ = writeln!(s, "\nsimulation (transient from the initial state):");
        let _ = writeln!(
            s,
            "  observed: {} at t = {} (max |dy/dt| = {:.3e} V/s)",
            match o.outcome {
                Outcome::SteadyState => "steady state",
                Outcome::Diverged => "DIVERGED",
                Outcome::NotSteady => "still moving",
            },
            fmt(o.time),
            o.final_rate
        );
        if o.outcome == Outcome::Diverged {
            let _ = writeln!(s, "  diverging nodes: {}", o.diverging_nodes.join(", "));
        } else {
            let _ = writeln!(
                s,
                "  clusters (|Δy| ≤ {} V): {}",
                fmt(o.cluster_tolerance),
                o.clusters.len()
            );
            for k in o.clusters.iter().take(20) {
                let _ = writeln!(s, "    {:>14.8} {{{}}}", k.value, k.nodes.join(", "));
            }
        }
        for (e, z) in &o.attacker_tensions {
            let _ = writeln!(s, "  final tension of {e}: {z:.6}");
        }
        let _ = writeln!(
            s,
            "  predicted: {} (counts {}), observed: {} -> {}",
            r.verdict.name(),
            list(&r.possible_cluster_counts),
            match o.outcome {
                Outcome::Diverged => "divergence".to_string(),
                _ => format!("{} cluster(s)", o.clusters.len()),
            },
            if o.consistent {
                "consistent"
            } else {
                "NOT consistent"
            }
        );
        let _ = writeln!(s, "  {}", o.comparison);
    }
    s
}
