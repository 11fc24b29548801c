//! The paper's results applied to a netlist: the network class
//! (Definition 6), Theorem 1 with Corollaries 1–3, Theorem 2 with
//! Corollaries 5–7 for the non-strictly-positive edges (ψ̄ by Algorithm 1),
//! and one verdict.

use crate::bounds::{corollary3, printed_bounds};
use crate::edge::{classify, fmt, EdgeReport, SignClass, ZeroPiece};
use sncircuit_model::graph::blocks;
use sncircuit_model::{Circuit, EdgeFunction, Family};
use sncircuit_solve::linsys::BackendChoice;
use sncircuit_solve::sweep::{grid, sweep, two_terminal, SweepSpec};
use sncircuit_solve::system::SweepParam;

/// What to analyse and how finely.
#[derive(Debug, Clone)]
pub struct Config {
    /// The range [−N, N] of tensions the sampled facts cover.
    pub range: f64,
    /// Samples of ζ on [−N, N] for Algorithm 1 (made odd so that 0 is one).
    pub points: usize,
    /// Corollary 3 bounds for lim y_a − y_b.
    pub pair: Option<(String, String)>,
    /// |ψ_k̂ + ψ̄| at or below this counts as zero (default: 1e-6 of the
    /// largest |ψ̄| or |ψ_k̂| on the range, plus 1e-12).
    pub zero_tol: Option<f64>,
    pub backend: BackendChoice,
}

impl Default for Config {
    fn default() -> Config {
        Config {
            range: 100.0,
            points: 401,
            pair: None,
            zero_tol: None,
            backend: BackendChoice::Auto,
        }
    }
}

/// The verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum VerdictKind {
    /// y(t) → β·1 (a theorem applies and says so).
    Agreement,
    /// y(t) converges; clusters are possible.
    Convergence,
    /// A hypothesis-checked criterion fails at a witness tension: the
    /// theory does not guarantee convergence.
    NotGuaranteed,
    /// A hypothesis of every applicable result fails.
    NoVerdict,
}

impl VerdictKind {
    pub fn name(self) -> &'static str {
        match self {
            VerdictKind::Agreement => "agreement",
            VerdictKind::Convergence => "convergence",
            VerdictKind::NotGuaranteed => "not-guaranteed",
            VerdictKind::NoVerdict => "no-verdict",
        }
    }
}

/// Definition 6.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum NetClass {
    StrictlyPositive,
    Positive,
    Signed,
}

impl NetClass {
    pub fn name(self) -> &'static str {
        match self {
            NetClass::StrictlyPositive => "strictly positive network",
            NetClass::Positive => "positive network",
            NetClass::Signed => "signed network",
        }
    }
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct NetworkReport {
    pub class: NetClass,
    /// The netlist is of the paper's form: single-integrator nodes (grounded
    /// capacitors) coupled only by edges between them, ψ_k(0) = 0, connected.
    pub paper_form: bool,
    pub paper_form_issues: Vec<String>,
    pub connected: bool,
    /// Components of G_> = (V, E_>).
    pub strictly_positive_components: Vec<Vec<String>>,
    pub non_positive_edges: Vec<String>,
    pub non_strictly_positive_edges: Vec<String>,
    pub total_capacitance: f64,
    /// Σ C_i y_i(0).
    pub initial_charge: f64,
    /// Where y(0) comes from.
    pub initial_state: &'static str,
}

/// One result of the paper and what it says here.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Prediction {
    pub result: &'static str,
    pub applies: bool,
    pub detail: String,
}

/// The Remark after Corollary 5 for linear networks.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LinearTest {
    /// Effective resistance between k̂'s terminals without k̂ (dense pseudoinverse).
    pub r_bar: f64,
    pub inverse_r_bar: f64,
    pub w: f64,
    /// |w| < 1/r̄ for a negative w (w > −1/r̄ in general): agreement.
    pub passes: bool,
    /// max |μ̄ − ζ/r̄| / max|μ̄| over the Algorithm 1 samples (a cross-check).
    pub sweep_relative_deviation: f64,
}

/// One sample of the attacker criterion.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Sample {
    pub zeta: f64,
    pub psi_hat: f64,
    pub psi_bar: f64,
}

/// Theorem 2 and its corollaries for one non-strictly-positive edge k̂.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Attacker {
    pub edge: String,
    pub p: String,
    pub q: String,
    pub sign: SignClass,
    /// Nodes of the block (2-connected component) holding k̂: every cycle
    /// through k̂ lies in it.
    pub block_nodes: Vec<String>,
    pub block_edges: Vec<String>,
    /// Exactly one cycle contains k̂ (its block is a cycle).
    pub single_cycle: bool,
    /// How ψ̄ was obtained.
    pub psi_bar_method: String,
    /// Proposition 3's sufficient condition for ψ̄ to exist holds.
    pub exists_by_proposition3: bool,
    /// ζ_k̂(0) = y_p(0) − y_q(0).
    pub initial_tension: f64,
    pub zero_tol: f64,
    /// min and max of (ψ_k̂ + ψ̄)/ζ over the samples ζ ≠ 0, and where.
    pub min_ratio: f64,
    pub at_min: f64,
    pub max_ratio: f64,
    pub at_max: f64,
    /// Definitions 3–4 applied to ψ_k̂ + ψ̄ on the samples: "input strictly
    /// passive", "passive, not strictly", "active", "input strictly active"
    /// or "neither".
    pub sum_class: String,
    /// Samples where |ψ_k̂ + ψ̄| ≤ zero_tol, as points and intervals.
    pub zero_set: Vec<ZeroPiece>,
    /// Tensions where (ψ_k̂ + ψ̄)·ζ changes sign (linear interpolation between samples).
    pub sign_changes: Vec<f64>,
    /// (ψ_k̂ + ψ̄)·ζ ≥ −zero_tol·|ζ| at every sample of [−N, N].
    pub holds_on_range: bool,
    /// The sample where (ψ_k̂ + ψ̄)·sgn ζ is most negative, when it fails.
    pub witness: Option<f64>,
    /// Probes beyond the range: (ζ, (ψ_k̂ + ψ̄)·sgn ζ).
    pub beyond_range: Vec<(f64, f64)>,
    /// The verdict rests on samples of [−N, N] (not a closed form).
    pub range_only: bool,
    /// The result that decides this edge.
    pub corollary: String,
    /// Cluster counts allowed by Corollary 7 (1 or the cycle length), when it applies.
    pub corollary7_counts: Option<Vec<usize>>,
    pub linear: Option<LinearTest>,
    pub samples: Vec<Sample>,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct PairBounds {
    pub a: String,
    pub b: String,
    pub applies: bool,
    pub detail: String,
    pub z_min: Option<f64>,
    pub z_max: Option<f64>,
    /// The formula as printed in the paper (simple paths; small graphs).
    pub printed_z_min: Option<f64>,
    pub printed_z_max: Option<f64>,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct Report {
    pub range: f64,
    pub points: usize,
    pub nodes: Vec<String>,
    pub edges: Vec<EdgeReport>,
    pub network: NetworkReport,
    pub predictions: Vec<Prediction>,
    pub attackers: Vec<Attacker>,
    pub bounds: Option<PairBounds>,
    pub verdict: VerdictKind,
    pub reason: String,
    pub failed_hypothesis: Option<String>,
    pub witness_zeta: Option<f64>,
    pub witness_edge: Option<String>,
    pub possible_cluster_counts: Vec<usize>,
    pub predicted_agreement_value: Option<f64>,
}

/// Initial potentials: `.ic` values, 0 V for nodes without one.
pub fn initial_state(c: &Circuit) -> (Vec<f64>, &'static str) {
    let any = c.nodes.iter().any(|n| n.ic.is_some());
    (
        c.nodes.iter().map(|n| n.ic.unwrap_or(0.0)).collect(),
        if any {
            ".ic (nodes without one at 0 V)"
        } else {
            "no .ic: every node at 0 V"
        },
    )
}

fn tidy(x: f64) -> f64 {
    x + 0.0
}

/// Effective resistance between p and q of the linear edges `keep`
/// (weights w), from the dense Moore–Penrose pseudoinverse of the Laplacian.
fn effective_resistance(c: &Circuit, keep: &[usize], p: usize, q: usize) -> f64 {
    let n = c.nodes.len();
    let mut l = nalgebra::DMatrix::<f64>::zeros(n, n);
    for &k in keep {
        let e = &c.edges[k];
        let w = e
            .func
            .params()
            .iter()
            .find(|x| x.0 == "w")
            .map(|x| x.1)
            .unwrap_or(0.0);
        let (Some(a), Some(b)) = (e.a.node(), e.b.node()) else {
            continue;
        };
        l[(a, a)] += w;
        l[(b, b)] += w;
        l[(a, b)] -= w;
        l[(b, a)] -= w;
    }
    let scale = l.amax().max(1e-300);
    match l.clone().pseudo_inverse(1e-12 * scale) {
        Ok(pi) => pi[(p, p)] + pi[(q, q)] - pi[(p, q)] - pi[(q, p)],
        Err(_) => f64::NAN,
    }
}

/// Zero set, sign changes and extremes of h(ζ) = ψ_k̂ + ψ̄ on the samples.
struct Criterion {
    min_ratio: f64,
    at_min: f64,
    max_ratio: f64,
    at_max: f64,
    zero_set: Vec<ZeroPiece>,
    sign_changes: Vec<f64>,
    holds: bool,
    witness: Option<f64>,
}

fn criterion(samples: &[Sample], tol: f64) -> Criterion {
    // Values within the zero tolerance are zero: what is left of them is the
    // sweep's (or the table's) rounding, not a property of the network.
    let h: Vec<f64> = samples
        .iter()
        .map(|s| s.psi_hat + s.psi_bar)
        .map(|h| if h.abs() <= tol { 0.0 } else { h })
        .collect();
    let z: Vec<f64> = samples.iter().map(|s| s.zeta).collect();
    let (mut min_r, mut at_min, mut max_r, mut at_max) =
        (f64::INFINITY, f64::NAN, f64::NEG_INFINITY, f64::NAN);
    let mut worst: Option<(f64, f64)> = None;
    for i in 0..z.len() {
        if z[i] == 0.0 {
            continue;
        }
        // Values equal to 1e-6 relative (an odd ψ̄ at ±ζ, computed to the
        // sweep's tolerance) keep the first sample, so that changes in ψ̄
        // below that accuracy do not move the reported extremum or witness
        // from one end of the range to the other.
        let tie = |a: f64, b: f64| {
            a.is_finite() && b.is_finite() && (a - b).abs() <= 1e-6 * a.abs().max(b.abs())
        };
        let r = h[i] / z[i];
        if r < min_r && !tie(r, min_r) {
            min_r = r;
            at_min = z[i];
        }
        if r > max_r && !tie(r, max_r) {
            max_r = r;
            at_max = z[i];
        }
        let s = h[i] * z[i].signum();
        if s < -tol && worst.is_none_or(|w| s < w.1 && !tie(s, w.1)) {
            worst = Some((z[i], s));
        }
    }
    // Zero set: runs of samples within tol (ζ = 0 always counts).
    let mut zero_set = Vec::new();
    let mut i = 0;
    while i < z.len() {
        if h[i].abs() <= tol || z[i] == 0.0 {
            let start = i;
            while i + 1 < z.len() && (h[i + 1].abs() <= tol || z[i + 1] == 0.0) {
                i += 1;
            }
            zero_set.push(if start == i {
                ZeroPiece::Point { at: tidy(z[i]) }
            } else {
                ZeroPiece::Interval {
                    lo: z[start],
                    hi: z[i],
                }
            });
        }
        i += 1;
    }
    // Sign changes of h·ζ, skipping samples within tol.
    let mut changes = Vec::new();
    let mut last: Option<(usize, f64)> = None;
    for i in 0..z.len() {
        if z[i] == 0.0 {
            continue;
        }
        let s = h[i] * z[i].signum();
        if s.abs() <= tol {
            continue;
        }
        if let Some((j, sj)) = last {
            if (sj > 0.0) != (s > 0.0) {
                // Linear interpolation of h·sgn(ζ) between the two samples.
                let t = sj / (sj - s);
                changes.push(z[j] + t * (z[i] - z[j]));
            }
        }
        last = Some((i, s));
    }
    Criterion {
        min_ratio: min_r,
        at_min,
        max_ratio: max_r,
        at_max,
        zero_set,
        sign_changes: changes,
        holds: worst.is_none(),
        witness: worst.map(|w| w.0),
    }
}

/// Algorithm 1 on `c` without `without`, between the terminals of edge k.
fn psi_bar(
    c: &Circuit,
    k: usize,
    without: &[String],
    values: Vec<f64>,
    backend: BackendChoice,
) -> Result<Vec<(f64, f64)>, String> {
    let e = &c.edges[k];
    let (cc, si) =
        two_terminal(c, c.term_name(e.a), c.term_name(e.b), without).map_err(|e| e.to_string())?;
    let spec = SweepSpec {
        param: SweepParam::VSource(si),
        values,
        record: vec![],
    };
    let r = sweep(&cc, &spec, backend).map_err(|e| format!("Algorithm 1 failed: {e}"))?;
    if !r.folds.is_empty() {
        return Err(format!(
            "the terminal relation folds at ζ = {} (several flows for one tension): ψ̄ is not a function",
            fmt(r.folds[0].value)
        ));
    }
    let out: Vec<(f64, f64)> = r.points.iter().map(|p| (p.value, p.response)).collect();
    if out.iter().any(|p| !p.1.is_finite()) {
        return Err("Algorithm 1 returned a non-finite flow".into());
    }
    Ok(out)
}

/// Analyses a circuit. `Err` only for bad requests (an unknown `--pair` node).
pub fn analyze(c: &Circuit, cfg: &Config) -> Result<Report, String> {
    let n_range = cfg.range;
    let nn = c.nodes.len();
    let edges: Vec<EdgeReport> = (0..c.edges.len())
        .map(|k| classify(c, k, n_range))
        .collect();
    let names: Vec<String> = c.nodes.iter().map(|n| n.name.clone()).collect();

    // The paper's form.
    let mut issues = Vec::new();
    for s in c.vsources.iter().chain(&c.isources) {
        issues.push(format!(
            "source `{}`: the paper's model has no sources (u = −Eμ only)",
            s.name
        ));
    }
    for e in &c.edges {
        if e.a.node().is_none() || e.b.node().is_none() {
            issues.push(format!(
                "edge `{}` goes to ground: the paper's edges join two nodes",
                e.name
            ));
        }
        let f0 = e.func.eval(0.0);
        if f0 != 0.0 {
            issues.push(format!("edge `{}` has ψ(0) = {} ≠ 0", e.name, fmt(f0)));
        }
    }
    if nn == 0 {
        issues.push("the network has no nodes".into());
    }
    let comps = c.components();
    let connected = comps.len() == 1 && !comps[0].grounded;
    if comps.len() > 1 {
        issues.push(format!(
            "the graph is not connected ({} components)",
            comps.len()
        ));
    }
    let paper_form = issues.is_empty();

    let all_pos = edges.iter().all(|e| e.sign.is_positive());
    let all_strict = edges.iter().all(|e| e.sign.is_strictly_positive());
    let class = if all_strict {
        NetClass::StrictlyPositive
    } else if all_pos {
        NetClass::Positive
    } else {
        NetClass::Signed
    };
    let s = crate::signed_structure(c);
    let gcomps: Vec<Vec<String>> = s
        .strictly_positive_components
        .iter()
        .map(|v| v.iter().map(|&i| names[i].clone()).collect())
        .collect();
    let hat: Vec<usize> = (0..edges.len())
        .filter(|&k| !edges[k].sign.is_strictly_positive())
        .collect();
    let (y0, how) = initial_state(c);
    let ctot: f64 = c.nodes.iter().map(|n| n.capacitance).sum();
    let q0 = c.charge(&y0);
    let network = NetworkReport {
        class,
        paper_form,
        paper_form_issues: issues.clone(),
        connected,
        strictly_positive_components: gcomps.clone(),
        non_positive_edges: edges
            .iter()
            .filter(|e| !e.sign.is_positive())
            .map(|e| e.name.clone())
            .collect(),
        non_strictly_positive_edges: hat.iter().map(|&k| edges[k].name.clone()).collect(),
        total_capacitance: ctot,
        initial_charge: q0,
        initial_state: how,
    };
    let mean = if ctot > 0.0 { q0 / ctot } else { f64::NAN };

    let mut preds = Vec::new();
    let spanning = gcomps.len() == 1;
    let not_form = |d: String| -> String {
        if paper_form {
            d
        } else {
            format!("not of the paper's form, so it does not apply ({d})")
        }
    };
    preds.push(Prediction {
        result: "Theorem 1",
        applies: paper_form && all_pos,
        detail: not_form(if all_pos {
            "positive network: ζ(t) converges to a point of I = I_1 × … × I_m, the outputs converge (one or several clusters)".into()
        } else {
            format!(
                "needs a positive network; not positive: {}",
                network.non_positive_edges.join(", ")
            )
        }),
    });
    preds.push(Prediction {
        result: "Corollary 1",
        applies: paper_form && all_strict,
        detail: not_form(if all_strict {
            "strictly positive network: ζ(t) → 0, agreement".into()
        } else {
            "needs every edge strictly positive".into()
        }),
    });
    preds.push(Prediction {
        result: "Corollary 2",
        applies: paper_form && all_pos && spanning,
        detail: not_form(if !all_pos {
            "needs a positive network".into()
        } else if spanning {
            "G_> spans all nodes and is connected: agreement".into()
        } else {
            format!(
                "G_> has {} components: each agrees internally, they may differ",
                gcomps.len()
            )
        }),
    });

    // Pair bounds (Corollary 3).
    let bounds = match &cfg.pair {
        None => None,
        Some((a, b)) => {
            let ia = c
                .node(a)
                .ok_or_else(|| format!("--pair: no node named `{a}`"))?;
            let ib = c
                .node(b)
                .ok_or_else(|| format!("--pair: no node named `{b}`"))?;
            let hulls: Vec<Option<(f64, f64)>> = edges.iter().map(|e| e.zero_hull).collect();
            let applies = paper_form && all_pos;
            let z = applies.then(|| corollary3(c, &hulls, ia, ib)).flatten();
            let printed = (applies && nn <= 16)
                .then(|| printed_bounds(c, &hulls, ia, ib))
                .flatten();
            let detail = if !applies {
                "Corollary 3 needs a positive network of the paper's form".to_string()
            } else if z.is_none() {
                "no path of edges with bounded equilibria joins the pair".to_string()
            } else {
                "shortest paths over y_a − y_b ≤ I_k^R (along), ≤ −I_k^L (against)".to_string()
            };
            Some(PairBounds {
                a: names[ia].clone(),
                b: names[ib].clone(),
                applies,
                detail,
                z_min: z.map(|x| x.0),
                z_max: z.map(|x| x.1),
                printed_z_min: printed.map(|x| x.0),
                printed_z_max: printed.map(|x| x.1),
            })
        }
    };

    // Theorem 2 and Corollaries 5–7 for the non-strictly-positive edges.
    let ends: Vec<(usize, usize)> = c
        .edges
        .iter()
        .map(|e| (e.a.node().unwrap_or(nn), e.b.node().unwrap_or(nn)))
        .collect();
    // Ground is vertex nn.
    let blk = blocks(nn + 1, &ends, &[]).of_edge;
    let mut attackers = Vec::new();
    let mut hyp_fail: Option<String> = None;
    if paper_form && !hat.is_empty() {
        for (x, &k1) in hat.iter().enumerate() {
            for &k2 in &hat[x + 1..] {
                if blk[k1] == blk[k2] && hyp_fail.is_none() {
                    hyp_fail = Some(format!(
                        "no two non-strictly-positive edges on one cycle (Theorem 2, Corollary 6): `{}` and `{}` lie on a common cycle",
                        edges[k1].name, edges[k2].name
                    ));
                }
            }
        }
        if hyp_fail.is_none() {
            if let Some(k) = (0..edges.len())
                .find(|&k| edges[k].sign.is_strictly_positive() && !edges[k].monotone)
            {
                hyp_fail = Some(format!(
                    "every strictly positive edge monotone (Theorem 2): `{}` ({}) is not",
                    edges[k].name, edges[k].function
                ));
            }
        }
        if hyp_fail.is_none() {
            let without: Vec<String> = hat.iter().map(|&k| c.edges[k].name.clone()).collect();
            let mut npts = cfg.points.max(3);
            // (`usize::is_multiple_of` is newer than rust-version 1.86.)
            if npts & 1 == 0 {
                npts += 1;
            }
            let values = grid(-n_range, n_range, Some(npts), None).map_err(|e| e.to_string())?;
            let keep: Vec<usize> = (0..edges.len())
                .filter(|&k| edges[k].sign.is_strictly_positive())
                .collect();
            let prop2 = keep.iter().all(|&k| {
                let t = c.edges[k].func.traits();
                t.strictly_monotone && t.unbounded
            });
            let all_linear = c.edges.iter().all(|e| e.func.family() == Family::Linear);
            for &k in &hat {
                match attacker(
                    c,
                    k,
                    &edges,
                    &blk,
                    &without,
                    &values,
                    &keep,
                    prop2,
                    all_linear,
                    &y0,
                    cfg,
                    hat.len(),
                ) {
                    Ok(a) => attackers.push(a),
                    Err(msg) => {
                        hyp_fail = Some(format!(
                            "ψ̄ between the terminals of `{}` exists (Definition 7): {msg}",
                            edges[k].name
                        ));
                        break;
                    }
                }
            }
        }
    }

    // The verdict.
    let mut failed = None;
    let mut witness = None;
    let mut witness_edge = None;
    let all_counts: Vec<usize> = (1..=nn.max(1)).collect();
    let (verdict, reason, counts) = if !paper_form {
        failed = Some(format!("the paper's network model: {}", issues.join("; ")));
        (
            VerdictKind::NoVerdict,
            "the netlist is not of the paper's form, so no result applies".to_string(),
            all_counts.clone(),
        )
    } else {
        let att_ok = hyp_fail.is_none() && !attackers.is_empty();
        let att_fail = attackers.iter().find(|a| a.witness.is_some());
        let att_agree = att_ok
            && att_fail.is_none()
            && attackers.iter().all(|a| {
                a.corollary.starts_with("Corollary 5")
                    || a.corollary.starts_with("Corollary 6 with")
            });
        let cor7: Option<Vec<usize>> = if att_ok && att_fail.is_none() && attackers.len() == 1 {
            attackers[0].corollary7_counts.clone()
        } else {
            None
        };
        if all_pos {
            let m = gcomps.len();
            if spanning {
                (
                    VerdictKind::Agreement,
                    if all_strict {
                        "Corollary 1: every edge is strictly positive and the graph is connected"
                            .to_string()
                    } else {
                        "Corollary 2: the strictly positive edges span every node".to_string()
                    },
                    vec![1],
                )
            } else if att_agree {
                (
                    VerdictKind::Agreement,
                    "Theorem 1 gives convergence; Corollaries 5–6 with Corollary 4 give ζ → 0 for every non-strictly-positive edge, hence agreement".to_string(),
                    vec![1],
                )
            } else {
                let mut cs: Vec<usize> = (1..=m).collect();
                let mut why = format!(
                    "Theorem 1: the outputs converge; G_> has {m} components, so at most {m} clusters"
                );
                if let Some(c7) = &cor7 {
                    cs.retain(|x| c7.contains(x));
                    why.push_str(&format!(
                        "; Corollary 7 allows {}",
                        c7.iter()
                            .map(|x| x.to_string())
                            .collect::<Vec<_>>()
                            .join(" or ")
                    ));
                }
                (VerdictKind::Convergence, why, cs)
            }
        } else if let Some(h) = &hyp_fail {
            failed = Some(h.clone());
            (
                VerdictKind::NoVerdict,
                "signed network: Theorem 1 needs every edge positive, and a hypothesis of Theorem 2 / Corollary 6 fails".to_string(),
                all_counts.clone(),
            )
        } else if let Some(a) = att_fail {
            witness = a.witness;
            witness_edge = Some(a.edge.clone());
            let w = a.witness.unwrap_or(f64::NAN);
            let inside = w.abs() <= n_range;
            (
                VerdictKind::NotGuaranteed,
                format!(
                    "(ψ_{k} + ψ̄)·ζ < 0 at ζ = {} ({}): Theorem 2's condition fails, convergence is not guaranteed",
                    fmt(w),
                    if inside { "on the range" } else { "beyond the range" },
                    k = a.edge
                ),
                all_counts.clone(),
            )
        } else if att_agree {
            (
                VerdictKind::Agreement,
                if attackers.len() == 1 {
                    format!(
                        "Corollary 5: (ψ_{} + ψ̄)·ζ ≥ 0 on the samples, = 0 only at ζ = 0",
                        attackers[0].edge
                    )
                } else {
                    "Corollary 6 with Corollary 4: every (ψ_k̂ + ψ̄)·ζ ≥ 0, = 0 only at 0".to_string()
                },
                vec![1],
            )
        } else {
            let (cs, why) = match &cor7 {
                Some(c7) => (
                    c7.clone(),
                    format!(
                        "Theorem 2: the outputs converge; the condition is met with equality away from 0, so clusters are possible; Corollary 7 allows {}",
                        c7.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(" or ")
                    ),
                ),
                None => (
                    all_counts.clone(),
                    if attackers.len() == 1 {
                        "Theorem 2: the outputs converge; clusters are possible (more than one cycle through the edge, so Corollary 7 does not fix their number)".to_string()
                    } else {
                        "Corollary 6: the outputs converge; clusters are possible (Corollary 7 needs a single non-strictly-positive edge)".to_string()
                    },
                ),
            };
            (VerdictKind::Convergence, why, cs)
        }
    };
    let predicted = (verdict == VerdictKind::Agreement).then_some(mean);
    Ok(Report {
        range: n_range,
        points: cfg.points,
        nodes: names,
        edges,
        network,
        predictions: {
            let mut p = preds;
            p.extend(attacker_predictions(&attackers, &hyp_fail, &hat));
            p
        },
        attackers,
        bounds,
        verdict,
        reason,
        failed_hypothesis: failed,
        witness_zeta: witness,
        witness_edge,
        possible_cluster_counts: counts,
        predicted_agreement_value: predicted,
    })
}

fn attacker_predictions(att: &[Attacker], hyp: &Option<String>, hat: &[usize]) -> Vec<Prediction> {
    let mut v = Vec::new();
    if hat.is_empty() {
        return v;
    }
    let single = hat.len() == 1;
    let name = if single { "Theorem 2" } else { "Corollary 6" };
    if let Some(h) = hyp {
        v.push(Prediction {
            result: name,
            applies: false,
            detail: format!("hypothesis fails: {h}"),
        });
        return v;
    }
    let fails: Vec<&Attacker> = att.iter().filter(|a| a.witness.is_some()).collect();
    v.push(Prediction {
        result: name,
        applies: fails.is_empty(),
        detail: if fails.is_empty() {
            "(ψ_k̂ + ψ̄)·ζ ≥ 0 on the samples: u(t) → 0 and μ_k̂ + μ̄ → 0".into()
        } else {
            format!(
                "the condition fails for {} at ζ = {}",
                fails[0].edge,
                fmt(fails[0].witness.unwrap_or(f64::NAN))
            )
        },
    });
    if fails.is_empty() {
        let agree = att
            .iter()
            .all(|a| a.zero_set == vec![ZeroPiece::Point { at: 0.0 }]);
        v.push(Prediction {
            result: if single {
                "Corollary 5"
            } else {
                "Corollary 6 with Corollary 4"
            },
            applies: agree,
            detail: if agree {
                "the sum vanishes only at ζ = 0: agreement".into()
            } else {
                "the sum vanishes away from 0: clusters possible".into()
            },
        });
        if single {
            let a = &att[0];
            v.push(Prediction {
                result: "Corollary 7",
                applies: a.corollary7_counts.is_some(),
                detail: match &a.corollary7_counts {
                    Some(c) => format!(
                        "one cycle through {} ({} nodes): 1 or {} clusters",
                        a.edge,
                        c.last().copied().unwrap_or(1),
                        c.last().copied().unwrap_or(1)
                    ),
                    None => format!(
                        "needs exactly one cycle through {} (its block has {} edges on {} nodes)",
                        a.edge,
                        a.block_edges.len(),
                        a.block_nodes.len()
                    ),
                },
            });
        }
    }
    v
}

#[allow(clippy::too_many_arguments)]
fn attacker(
    c: &Circuit,
    k: usize,
    edges: &[EdgeReport],
    blk: &[usize],
    without: &[String],
    values: &[f64],
    keep: &[usize],
    prop2: bool,
    all_linear: bool,
    y0: &[f64],
    cfg: &Config,
    n_hat: usize,
) -> Result<Attacker, String> {
    let e = &c.edges[k];
    let f: &dyn EdgeFunction = e.func.as_ref();
    let nn = c.nodes.len();
    let block_edges: Vec<usize> = (0..c.edges.len()).filter(|&j| blk[j] == blk[k]).collect();
    let mut bn: Vec<usize> = block_edges
        .iter()
        .flat_map(|&j| {
            [
                c.edges[j].a.node().unwrap_or(nn),
                c.edges[j].b.node().unwrap_or(nn),
            ]
        })
        .collect();
    bn.sort_unstable();
    bn.dedup();
    let bridge = block_edges.len() == 1;
    let single_cycle = !bridge && block_edges.len() == bn.len();
    let (p, q) = (e.a.node().unwrap_or(0), e.b.node().unwrap_or(0));
    let (psi_bar_method, pts) = if bridge {
        (
            "none needed: the edge is a bridge, its terminals are disconnected without it, ψ̄ ≡ 0"
                .to_string(),
            values.iter().map(|&z| (z, 0.0)).collect::<Vec<_>>(),
        )
    } else {
        (
            format!(
                "Algorithm 1 (dc sweep {} {} on [{}, {}], {} points, without {})",
                c.term_name(e.a),
                c.term_name(e.b),
                fmt(-cfg.range),
                fmt(cfg.range),
                values.len(),
                without.join(", ")
            ),
            psi_bar(c, k, without, values.to_vec(), cfg.backend)?,
        )
    };
    let samples: Vec<Sample> = pts
        .iter()
        .map(|&(z, mb)| Sample {
            zeta: z,
            psi_hat: f.eval(z),
            psi_bar: mb,
        })
        .collect();
    let scale = samples
        .iter()
        .map(|s| s.psi_bar.abs().max(s.psi_hat.abs()))
        .fold(0.0, f64::max);
    let tol = cfg.zero_tol.unwrap_or(1e-6 * scale + 1e-12);
    let cr = criterion(&samples, tol);

    // Linear networks: the closed form ψ̄ = ζ/r̄.
    let linear = if all_linear && !bridge {
        let r = effective_resistance(c, keep, p, q);
        let w = f
            .params()
            .iter()
            .find(|x| x.0 == "w")
            .map(|x| x.1)
            .unwrap_or(f64::NAN);
        let maxmu = samples
            .iter()
            .map(|s| s.psi_bar.abs())
            .fold(0.0, f64::max)
            .max(1e-300);
        let dev = samples
            .iter()
            .map(|s| (s.psi_bar - s.zeta / r).abs())
            .fold(0.0, f64::max)
            / maxmu;
        Some(LinearTest {
            r_bar: r,
            inverse_r_bar: 1.0 / r,
            w,
            passes: w > -1.0 / r,
            sweep_relative_deviation: dev,
        })
    } else {
        None
    };

    // Probes beyond the range (not for closed forms).
    let mut beyond = Vec::new();
    let closed = linear.is_some() || (bridge && f.traits().exact);
    if !closed {
        for sgn in [1.0, -1.0] {
            let vals: Vec<f64> = [2.0, 5.0, 10.0]
                .iter()
                .map(|m| sgn * m * cfg.range)
                .collect();
            let got = if bridge {
                Ok(vals.iter().map(|&z| (z, 0.0)).collect::<Vec<_>>())
            } else {
                psi_bar(c, k, without, vals, cfg.backend)
            };
            if let Ok(got) = got {
                for (z, mb) in got {
                    beyond.push((z, (f.eval(z) + mb) * z.signum()));
                }
            }
        }
    }
    let beyond_fail = beyond
        .iter()
        .filter(|b| b.1 < -tol)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|b| b.0);

    let (mut holds, mut witness, zero_set) = (cr.holds, cr.witness, cr.zero_set.clone());
    let mut zero_only = zero_set == vec![ZeroPiece::Point { at: 0.0 }];
    if let Some(lt) = &linear {
        // Exact: h(ζ) = (w + 1/r̄)·ζ.
        holds = lt.w >= -lt.inverse_r_bar * (1.0 + 1e-12);
        witness = (!holds).then_some(cfg.range);
        zero_only = lt.passes;
    }
    if holds && witness.is_none() {
        if let Some(b) = beyond_fail {
            witness = Some(b);
            holds = false;
        }
    }
    let cor7 = (n_hat == 1 && single_cycle).then(|| vec![1, bn.len()]);
    let corollary = if !holds {
        "Theorem 2's condition fails".to_string()
    } else if zero_only {
        if n_hat == 1 {
            "Corollary 5 (agreement)".into()
        } else {
            "Corollary 6 with Corollary 4 (ζ_k̂ → 0)".into()
        }
    } else if n_hat == 1 {
        if cor7.is_some() {
            "Theorem 2 with Corollary 7 (convergence, 1 or cycle-length clusters)".into()
        } else {
            "Theorem 2 (convergence)".into()
        }
    } else {
        "Corollary 6 (convergence)".into()
    };
    let pot = |t: sncircuit_model::Term| t.node().map(|i| y0[i]).unwrap_or(0.0);
    Ok(Attacker {
        edge: e.name.clone(),
        p: c.term_name(e.a).to_string(),
        q: c.term_name(e.b).to_string(),
        sign: edges[k].sign,
        block_nodes: bn
            .iter()
            .map(|&i| {
                if i == nn {
                    "0".to_string()
                } else {
                    c.nodes[i].name.clone()
                }
            })
            .collect(),
        block_edges: block_edges
            .iter()
            .map(|&j| c.edges[j].name.clone())
            .collect(),
        single_cycle,
        psi_bar_method,
        exists_by_proposition3: prop2,
        initial_tension: pot(e.a) - pot(e.b),
        zero_tol: tol,
        sum_class: if cr.min_ratio > 0.0 {
            format!(
                "input strictly passive on the samples, ε = {}",
                fmt(cr.min_ratio)
            )
        } else if cr.max_ratio < 0.0 {
            format!(
                "input strictly active on the samples, ε = {}",
                fmt(-cr.max_ratio)
            )
        } else if holds {
            "passive, not strictly (zero away from 0)".to_string()
        } else if samples
            .iter()
            .all(|s| (s.psi_hat + s.psi_bar) * s.zeta <= tol * s.zeta.abs())
        {
            "active, not strictly".to_string()
        } else {
            "neither passive nor active".to_string()
        },
        min_ratio: cr.min_ratio,
        at_min: cr.at_min,
        max_ratio: cr.max_ratio,
        at_max: cr.at_max,
        zero_set,
        sign_changes: cr.sign_changes,
        holds_on_range: cr.holds,
        witness,
        beyond_range: beyond,
        range_only: !closed,
        corollary,
        corollary7_counts: cor7,
        linear,
        samples,
    })
}
