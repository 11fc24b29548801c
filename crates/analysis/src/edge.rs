//! Per-edge classification (paper, section II): the sign class of
//! Definitions 3–5 with witnesses, input strict passivity with its ε on the
//! range [−N, N] (kept apart from the sign: a power law with α < 1 is
//! strictly positive but its ε tends to 0 as |ζ| → ∞), and the equilibrium
//! set I_k on the range.
//!
//! Built-in families are classified in closed form; behavioural (`B`)
//! expression edges are sampled, and their zeros found by root bracketing on
//! [−N, N]. Every report says which method produced it.

use sncircuit_model::{Circuit, EdgeFunction, Family, Sign, ZeroSet};

/// How a fact was obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// From the family's closed form.
    ClosedForm,
    /// By sampling ψ (and bracketing its roots) on a grid.
    Sampled,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::ClosedForm => "closed form",
            Method::Sampled => "sampled",
        }
    }
}

/// A piece of a zero set: a point or a closed interval.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum ZeroPiece {
    Point { at: f64 },
    Interval { lo: f64, hi: f64 },
}

impl ZeroPiece {
    pub fn lo(&self) -> f64 {
        match *self {
            ZeroPiece::Point { at } => at,
            ZeroPiece::Interval { lo, .. } => lo,
        }
    }
    pub fn hi(&self) -> f64 {
        match *self {
            ZeroPiece::Point { at } => at,
            ZeroPiece::Interval { hi, .. } => hi,
        }
    }
    /// `{0}` or `[−9, 9]`-style text.
    pub fn text(&self) -> String {
        match *self {
            ZeroPiece::Point { at } => fmt(at),
            ZeroPiece::Interval { lo, hi } => format!("[{}, {}]", fmt(lo), fmt(hi)),
        }
    }
}

/// Compact number formatting for reports: up to 6 significant digits.
pub fn fmt(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    if !x.is_finite() {
        return if x.is_nan() {
            "NaN".into()
        } else if x > 0.0 {
            "inf".into()
        } else {
            "-inf".into()
        };
    }
    let a = x.abs();
    if (1e-4..1e6).contains(&a) {
        let s = format!("{:.*}", (5 - a.log10().floor() as i32).max(0) as usize, x);
        let s = if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        };
        if s == "-0" {
            "0".into()
        } else {
            s
        }
    } else {
        // Mantissa to 6 significant digits, trailing zeros dropped: 1e-6, 9.15439e-6.
        let s = format!("{x:.5e}");
        match s.split_once('e') {
            Some((m, e)) if m.contains('.') => {
                format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.'))
            }
            _ => s,
        }
    }
}

/// The sign class of an edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SignClass {
    StrictlyPositive,
    Positive,
    StrictlyNegative,
    Negative,
    /// ψ ≡ 0: both positive and negative (and neither strictly).
    Zero,
    /// Neither positive nor negative.
    Neither,
}

impl SignClass {
    pub fn from_sign(s: Sign) -> SignClass {
        match s {
            Sign::StrictlyPositive => SignClass::StrictlyPositive,
            Sign::Positive => SignClass::Positive,
            Sign::StrictlyNegative => SignClass::StrictlyNegative,
            Sign::Negative => SignClass::Negative,
            Sign::Zero => SignClass::Zero,
            Sign::Indefinite => SignClass::Neither,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            SignClass::StrictlyPositive => "strictly positive",
            SignClass::Positive => "positive",
            SignClass::StrictlyNegative => "strictly negative",
            SignClass::Negative => "negative",
            SignClass::Zero => "zero (positive and negative)",
            SignClass::Neither => "neither positive nor negative",
        }
    }
    pub fn is_positive(self) -> bool {
        matches!(
            self,
            SignClass::StrictlyPositive | SignClass::Positive | SignClass::Zero
        )
    }
    pub fn is_strictly_positive(self) -> bool {
        self == SignClass::StrictlyPositive
    }
}

/// A tension with the flow there: evidence for a classification.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Witness {
    pub tension: f64,
    pub flow: f64,
}

/// Input strict passivity (Definition 3 ii) and its active counterpart
/// (Definition 4 ii), separately from the sign.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Passivity {
    /// inf ψ(ζ)/ζ over 0 < |ζ| ≤ N: the largest ε with ζψ(ζ) ≥ εζ² on the range.
    pub epsilon_on_range: f64,
    /// sup ψ(ζ)/ζ over 0 < |ζ| ≤ N.
    pub sup_ratio_on_range: f64,
    /// ε > 0 on the range.
    pub input_strictly_passive_on_range: bool,
    /// ζψ(ζ) ≤ −εζ² on the range with ε > 0.
    pub input_strictly_active_on_range: bool,
    /// inf ψ(ζ)/ζ over all ζ ≠ 0 (the family's sector, closed form for built-ins).
    pub epsilon_global: f64,
    pub input_strictly_passive: bool,
    pub input_strictly_active: bool,
    pub method: Method,
}

/// Everything the report says about one edge.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EdgeReport {
    pub index: usize,
    pub name: String,
    pub from: String,
    pub to: String,
    pub function: String,
    pub family: &'static str,
    pub sign: SignClass,
    pub sign_method: Method,
    /// For "neither": a tension with ζψ(ζ) > 0 and one with ζψ(ζ) < 0. For a
    /// positive (negative) edge that is not strictly so: a non-zero
    /// equilibrium.
    pub witnesses: Vec<Witness>,
    pub monotone: bool,
    pub passivity: Passivity,
    /// I_k ∩ [−N, N].
    pub zeros: Vec<ZeroPiece>,
    pub zeros_method: Method,
    /// The smallest interval [I^L, I^R] holding all of I_k on the whole line
    /// (Corollary 3), when it is bounded.
    pub zero_hull: Option<(f64, f64)>,
}

/// The grid used to sample edge functions on [−N, N]: 0, a geometric part
/// from N·1e-9 and a uniform part, on both sides.
pub fn sample_grid(n: f64, uniform: usize) -> Vec<f64> {
    let mut g = vec![0.0];
    let mut x = n * 1e-9;
    while x < n {
        g.push(x);
        x *= 1.02;
    }
    for k in 1..=uniform {
        g.push(n * k as f64 / uniform as f64);
    }
    let neg: Vec<f64> = g.iter().filter(|v| **v > 0.0).map(|v| -v).collect();
    g.extend(neg);
    g.sort_by(|a, b| a.total_cmp(b));
    g.dedup();
    g
}

fn param(f: &dyn EdgeFunction, name: &str) -> f64 {
    f.params()
        .iter()
        .find(|(k, _)| *k == name)
        .map(|p| p.1)
        .unwrap_or(f64::NAN)
}

/// (inf, sup) of ψ(ζ)/ζ over 0 < |ζ| ≤ n: closed form for the families
/// where it is elementary, otherwise sampled.
pub fn ratio_range(f: &dyn EdgeFunction, n: f64) -> ((f64, f64), Method) {
    match f.family() {
        Family::Linear => {
            let w = param(f, "w");
            ((w, w), Method::ClosedForm)
        }
        Family::Power => {
            let (w, a) = (param(f, "w"), param(f, "alpha"));
            // ψ/ζ = w·|ζ|^{α−1}: at |ζ| = N, and its limit at 0.
            let at_n = w * n.powf(a - 1.0);
            let at_0 = if a < 1.0 {
                w.signum() * f64::INFINITY
            } else if a > 1.0 {
                0.0
            } else {
                w
            };
            let at_0 = if w == 0.0 { 0.0 } else { at_0 };
            ((at_n.min(at_0), at_n.max(at_0)), Method::ClosedForm)
        }
        Family::DeadZone => {
            let (w, d) = (param(f, "w"), param(f, "d"));
            // ψ/ζ = 0 on (0, d], w(1 − d/|ζ|) beyond: monotone in |ζ|.
            let at_n = if n > d { w * (1.0 - d / n) } else { 0.0 };
            ((at_n.min(0.0), at_n.max(0.0)), Method::ClosedForm)
        }
        Family::Tanh => {
            let (is, vs) = (param(f, "is"), param(f, "vs"));
            // ψ/ζ = is·tanh(ζ/vs)/ζ, monotone in |ζ| from is/vs at 0.
            let at_n = is * (n / vs).tanh() / n;
            let at_0 = is / vs;
            ((at_n.min(at_0), at_n.max(at_0)), Method::ClosedForm)
        }
        Family::Chua => {
            let (ga, gb, bp) = (param(f, "ga"), param(f, "gb"), param(f, "bp"));
            // ga inside |ζ| ≤ bp; beyond, gb + (ga − gb)·bp/|ζ|, monotone.
            let at_n = if n > bp { gb + (ga - gb) * bp / n } else { ga };
            ((ga.min(at_n), ga.max(at_n)), Method::ClosedForm)
        }
        _ => {
            let mut lo = f64::INFINITY;
            let mut hi = f64::NEG_INFINITY;
            for v in sample_grid(n, 4000) {
                if v == 0.0 {
                    continue;
                }
                let r = f.eval(v) / v;
                if r.is_finite() {
                    lo = lo.min(r);
                    hi = hi.max(r);
                }
            }
            ((lo, hi), Method::Sampled)
        }
    }
}

/// Zeros of ψ on [−n, n] by sampling and root bracketing: runs of exact zeros
/// become intervals (their ends refined by bisection), sign changes become
/// points (bisection to machine precision).
pub fn bracket_zeros(f: &dyn Fn(f64) -> f64, n: f64) -> Vec<ZeroPiece> {
    let g = sample_grid(n, 4000);
    let y: Vec<f64> = g.iter().map(|&v| f(v)).collect();
    let mut out: Vec<ZeroPiece> = Vec::new();
    let mut i = 0;
    while i < g.len() {
        if y[i] == 0.0 {
            let start = i;
            while i + 1 < g.len() && y[i + 1] == 0.0 {
                i += 1;
            }
            let lo = if start > 0 {
                edge_of_zero_run(f, g[start - 1], g[start])
            } else {
                g[start]
            };
            let hi = if i + 1 < g.len() {
                edge_of_zero_run(f, g[i + 1], g[i])
            } else {
                g[i]
            };
            out.push(if lo == hi {
                ZeroPiece::Point { at: lo }
            } else {
                ZeroPiece::Interval { lo, hi }
            });
        } else if i + 1 < g.len()
            && y[i + 1] != 0.0
            && (y[i] > 0.0) != (y[i + 1] > 0.0)
            && y[i].is_finite()
            && y[i + 1].is_finite()
        {
            out.push(ZeroPiece::Point {
                at: bisect(f, g[i], g[i + 1]),
            });
        }
        i += 1;
    }
    out
}

/// The boundary between a non-zero sample `nz` and a zero sample `z`.
fn edge_of_zero_run(f: &dyn Fn(f64) -> f64, nz: f64, z: f64) -> f64 {
    let (mut a, mut b) = (nz, z);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if m == a || m == b {
            break;
        }
        if f(m) == 0.0 {
            b = m;
        } else {
            a = m;
        }
    }
    b
}

fn bisect(f: &dyn Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let fa = f(a);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if m == a || m == b {
            break;
        }
        let fm = f(m);
        if fm == 0.0 {
            return m;
        }
        if (fm > 0.0) == (fa > 0.0) {
            a = m;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

/// I_k ∩ [−n, n] from the family's closed-form zero set, or by bracketing.
pub fn zeros_on_range(f: &dyn EdgeFunction, n: f64) -> (Vec<ZeroPiece>, Method) {
    let t = f.traits();
    if !t.exact {
        return (bracket_zeros(&|v| f.eval(v), n), Method::Sampled);
    }
    let v = match &t.zeros {
        ZeroSet::Origin => vec![ZeroPiece::Point { at: 0.0 }],
        ZeroSet::Interval { lo, hi } => vec![ZeroPiece::Interval {
            lo: lo.max(-n),
            hi: hi.min(n),
        }],
        ZeroSet::Points { points } => points
            .iter()
            .filter(|p| p.abs() <= n)
            .map(|&at| ZeroPiece::Point { at })
            .collect(),
        ZeroSet::Periodic { period } => {
            let k = (n / period.abs()).floor() as i64;
            (-k..=k)
                .map(|j| ZeroPiece::Point {
                    at: j as f64 * period.abs(),
                })
                .collect()
        }
        ZeroSet::Everywhere => vec![ZeroPiece::Interval { lo: -n, hi: n }],
        ZeroSet::Sampled { .. } => return (bracket_zeros(&|v| f.eval(v), n), Method::Sampled),
    };
    (v, Method::ClosedForm)
}

/// The hull [I^L, I^R] of the whole zero set, when bounded.
pub fn zero_hull(f: &dyn EdgeFunction, on_range: &[ZeroPiece], n: f64) -> Option<(f64, f64)> {
    let t = f.traits();
    let hull = |v: &[ZeroPiece]| -> Option<(f64, f64)> {
        let lo = v.iter().map(|p| p.lo()).fold(f64::INFINITY, f64::min);
        let hi = v.iter().map(|p| p.hi()).fold(f64::NEG_INFINITY, f64::max);
        (lo.is_finite() && hi.is_finite()).then_some((lo.min(0.0), hi.max(0.0)))
    };
    if !t.exact {
        // Sampled: bounded as far as the range shows, unless a zero touches its ends.
        let h = hull(on_range)?;
        return (h.0 > -n && h.1 < n).then_some(h);
    }
    match &t.zeros {
        ZeroSet::Origin => Some((0.0, 0.0)),
        ZeroSet::Interval { lo, hi } => Some((*lo, *hi)),
        ZeroSet::Points { points } => {
            let lo = points.iter().copied().fold(0.0, f64::min);
            let hi = points.iter().copied().fold(0.0, f64::max);
            Some((lo, hi))
        }
        ZeroSet::Periodic { .. } | ZeroSet::Everywhere => None,
        ZeroSet::Sampled { .. } => {
            let h = hull(on_range)?;
            (h.0 > -n && h.1 < n).then_some(h)
        }
    }
}

/// Witnesses for a sign class, searched on the range grid (then on a wide
/// logarithmic grid if the range shows none).
fn witnesses(f: &dyn EdgeFunction, sign: SignClass, zeros: &[ZeroPiece], n: f64) -> Vec<Witness> {
    let w = |v: f64| Witness {
        tension: v,
        flow: f.eval(v),
    };
    match sign {
        SignClass::Neither => {
            let mut grids = vec![sample_grid(n, 2000)];
            grids.push(sample_grid(1e6, 2000));
            for g in grids {
                let mut best_pos: Option<(f64, f64)> = None;
                let mut best_neg: Option<(f64, f64)> = None;
                for v in g {
                    let p = v * f.eval(v);
                    if !p.is_finite() {
                        continue;
                    }
                    if p > 0.0 && best_pos.is_none_or(|b| p > b.1) {
                        best_pos = Some((v, p));
                    }
                    if p < 0.0 && best_neg.is_none_or(|b| p < b.1) {
                        best_neg = Some((v, p));
                    }
                }
                if let (Some(a), Some(b)) = (best_pos, best_neg) {
                    return vec![w(a.0), w(b.0)];
                }
            }
            vec![]
        }
        SignClass::Positive | SignClass::Negative => {
            // A non-zero equilibrium: the point of I_k nearest to 0 but not 0.
            let mut best: Option<f64> = None;
            for p in zeros {
                for c in [p.lo(), p.hi()] {
                    if c != 0.0 && best.is_none_or(|b| c.abs() < b.abs()) {
                        best = Some(c);
                    }
                }
                if let ZeroPiece::Interval { lo, hi } = *p {
                    if lo < 0.0 && hi > 0.0 {
                        let c = 0.5 * hi;
                        if best.is_none_or(|b| c.abs() < b.abs()) {
                            best = Some(c);
                        }
                    }
                }
            }
            best.map(|v| vec![w(v)]).unwrap_or_default()
        }
        _ => vec![],
    }
}

/// Classifies edge `k` of `c` on the range [−n, n].
pub fn classify(c: &Circuit, k: usize, n: f64) -> EdgeReport {
    let e = &c.edges[k];
    let f: &dyn EdgeFunction = e.func.as_ref();
    let t = f.traits();
    let sign = SignClass::from_sign(t.sign);
    let (zeros, zeros_method) = zeros_on_range(f, n);
    let ((lo, hi), rmethod) = ratio_range(f, n);
    let method = if t.exact { rmethod } else { Method::Sampled };
    // A sector end below 1e-200 in size is a limit 0 probed at a huge
    // tension (ψ bounded there): it is 0, not a strict ε.
    let clean = |x: f64| if x.abs() < 1e-200 { 0.0 } else { x };
    let (glo, ghi) = (clean(t.sector.0), clean(t.sector.1));
    let passivity = Passivity {
        epsilon_on_range: lo,
        sup_ratio_on_range: hi,
        input_strictly_passive_on_range: lo > 0.0,
        input_strictly_active_on_range: hi < 0.0,
        epsilon_global: glo,
        input_strictly_passive: glo > 0.0,
        input_strictly_active: ghi < 0.0,
        method,
    };
    let zero_hull = zero_hull(f, &zeros, n);
    EdgeReport {
        index: k,
        name: e.name.clone(),
        from: c.term_name(e.a).to_string(),
        to: c.term_name(e.b).to_string(),
        function: f.describe(),
        family: f.family().name(),
        sign,
        sign_method: if t.exact {
            Method::ClosedForm
        } else {
            Method::Sampled
        },
        witnesses: witnesses(f, sign, &zeros, n),
        monotone: t.monotone,
        passivity,
        zeros,
        zeros_method,
        zero_hull,
    }
}
