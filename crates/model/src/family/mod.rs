//! Edge-function families.
//!
//! Every edge is a voltage-controlled resistor `i = ψ(v)`. A family answers,
//! for a tension `v`: the current ψ(v), the exact slope ψ'(v), the cocontent
//! G(v) = ∫₀ᵛ ψ, and what it knows about itself ([`EdgeTraits`]: monotone?
//! odd? its sign in the sense of the paper's Definition 5, its equilibria
//! I_k, kinks, where its slope is unbounded).
//!
//! A new family is one file in this folder and one line in [`REGISTRY`].

pub mod chua;
pub mod deadzone;
pub mod expr;
pub mod interval;
pub mod josephson;
pub mod linear;
pub mod power;
pub mod pwl;
pub mod tanh;
pub mod tunnel;

use interval::Iv;
use std::fmt;
use std::sync::Arc;

/// The family an edge function belongs to (for summaries and export).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Family {
    Linear,
    Power,
    DeadZone,
    Chua,
    Tunnel,
    Josephson,
    Tanh,
    Pwl,
    Expr,
}

impl Family {
    pub fn name(self) -> &'static str {
        match self {
            Family::Linear => "linear",
            Family::Power => "power",
            Family::DeadZone => "deadzone",
            Family::Chua => "chua",
            Family::Tunnel => "tunnel",
            Family::Josephson => "josephson",
            Family::Tanh => "tanh",
            Family::Pwl => "pwl",
            Family::Expr => "expr",
        }
    }
}

/// The sign of an edge (paper, Definitions 2–4). "Strictly" is read as the
/// paper uses it in its examples and proofs: the only equilibrium is the
/// origin (I_k = {0}); the ε-bound of input strict passivity is reported
/// separately as the sector of the edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Sign {
    /// v·ψ(v) > 0 for every v ≠ 0.
    StrictlyPositive,
    /// v·ψ(v) ≥ 0 for every v, with zeros besides the origin.
    Positive,
    /// v·ψ(v) < 0 for every v ≠ 0.
    StrictlyNegative,
    /// v·ψ(v) ≤ 0 for every v, with zeros besides the origin.
    Negative,
    /// ψ ≡ 0: both positive and negative.
    Zero,
    /// Neither positive nor negative (e.g. a Josephson junction).
    Indefinite,
}

impl Sign {
    pub fn name(self) -> &'static str {
        match self {
            Sign::StrictlyPositive => "strictly positive",
            Sign::Positive => "positive",
            Sign::StrictlyNegative => "strictly negative",
            Sign::Negative => "negative",
            Sign::Zero => "zero",
            Sign::Indefinite => "indefinite",
        }
    }
    pub fn is_positive(self) -> bool {
        matches!(self, Sign::StrictlyPositive | Sign::Positive | Sign::Zero)
    }
    pub fn is_strictly_positive(self) -> bool {
        self == Sign::StrictlyPositive
    }
}

/// The equilibria I_k = {v : ψ(v) = 0}.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum ZeroSet {
    /// Only the origin.
    Origin,
    /// A closed interval containing the origin (dead zones).
    Interval { lo: f64, hi: f64 },
    /// Finitely many points (sorted, includes 0 when ψ(0) = 0).
    Points { points: Vec<f64> },
    /// Multiples of a period (Josephson: v = kπφ).
    Periodic { period: f64 },
    /// ψ ≡ 0.
    Everywhere,
    /// Found by sampling (expressions): intervals, possibly degenerate.
    Sampled { intervals: Vec<(f64, f64)> },
}

impl ZeroSet {
    /// The interval [I^L, I^R] around the origin used by the distance
    /// corollary, if the zero set around 0 is connected and bounded.
    pub fn around_origin(&self) -> Option<(f64, f64)> {
        match self {
            ZeroSet::Origin => Some((0.0, 0.0)),
            ZeroSet::Interval { lo, hi } => Some((*lo, *hi)),
            ZeroSet::Points { points } if points.contains(&0.0) => Some((0.0, 0.0)),
            ZeroSet::Periodic { .. } => Some((0.0, 0.0)),
            ZeroSet::Sampled { intervals } => intervals
                .iter()
                .find(|(a, b)| *a <= 0.0 && *b >= 0.0)
                .copied(),
            _ => None,
        }
    }
}

/// What an edge function knows about itself.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EdgeTraits {
    /// ψ is non-decreasing on ℝ.
    pub monotone: bool,
    /// ψ is strictly increasing on ℝ.
    pub strictly_monotone: bool,
    /// ψ(−v) = −ψ(v).
    pub odd: bool,
    /// ψ(v) → ±∞ as v → ±∞ (needed by the existence proposition).
    pub unbounded: bool,
    pub sign: Sign,
    pub zeros: ZeroSet,
    /// inf and sup of ψ(v)/v over v ≠ 0: the sector the edge lies in. An edge
    /// is input strictly passive iff the infimum is > 0.
    pub sector: (f64, f64),
    /// Tensions where ψ' jumps.
    pub kinks: Vec<f64>,
    /// Tensions where |ψ'| is unbounded (power law with α < 1 at 0).
    pub singular_slope: Vec<f64>,
    /// `true` when these facts are closed-form; `false` when found by
    /// sampling (expressions).
    pub exact: bool,
}

/// The edge-function contract.
pub trait EdgeFunction: Send + Sync + fmt::Debug {
    fn family(&self) -> Family;
    /// ψ(v).
    fn eval(&self, v: f64) -> f64;
    /// (ψ(v), ψ'(v)). The slope may be infinite where the traits say so.
    fn eval_slope(&self, v: f64) -> (f64, f64);
    /// G(v) = ∫₀ᵛ ψ(τ) dτ.
    fn cocontent(&self, v: f64) -> f64;
    fn traits(&self) -> &EdgeTraits;
    /// The current-controlled form v = ψ⁻¹(i), where ψ is strictly
    /// monotone and onto. Solvers use it for edges whose slope is unbounded.
    fn inverse(&self, _i: f64) -> Option<f64> {
        None
    }
    /// An ngspice B-source current expression in terms of the branch
    /// voltage expression `v` (e.g. `V(a,b)`).
    fn ngspice(&self, v: &str) -> String;
    /// `family(param=value ...)`, for summaries.
    fn describe(&self) -> String;
    /// Named parameters (for JSON and re-emission).
    fn params(&self) -> Vec<(&'static str, f64)>;
    /// (w, α) when this is the power law w·sgn(v)·|v|^α: solvers then keep
    /// the two numbers in flat arrays and call [`power::Power`]'s kernels
    /// directly (no dispatch, no pointer chase per edge on large networks).
    fn power_law(&self) -> Option<(f64, f64)> {
        None
    }
    /// The content F(μ) = ∫ψ⁻¹ = sup_v (μ·v − G(v)), the Legendre
    /// conjugate of the cocontent, for an edge that is monotone
    /// non-decreasing and whose content has a closed form. `Some(+∞)`
    /// outside the closure of ψ's range (a tanh edge beyond its saturation
    /// current). `None`: not available (a non-monotone edge, or an
    /// expression whose monotonicity is only sampled), and then no
    /// certificate can use this edge.
    fn content(&self, mu: f64) -> Option<f64> {
        self.content_iv(mu).map(|f| {
            if f.lo == f64::INFINITY {
                f64::INFINITY
            } else {
                f.mid()
            }
        })
    }
    /// An enclosure of the exact G(v) at the float `v` (rounding included),
    /// for certificates; `None` exactly when [`EdgeFunction::content_iv`] is.
    fn cocontent_iv(&self, _v: f64) -> Option<Iv> {
        None
    }
    /// An enclosure of the exact F(μ) at the float `μ`; `[+∞, +∞]` outside
    /// the domain of F.
    fn content_iv(&self, _mu: f64) -> Option<Iv> {
        None
    }
    /// An enclosure of the Fenchel–Young gap G(v) + F(μ) − v·μ ≥ 0 at the
    /// floats (v, μ); it is 0 exactly when μ = ψ(v). Families override the
    /// default (which cancels catastrophically near μ = ψ(v)) with a form
    /// whose rounding error is proportional to |μ − ψ(v)|.
    fn fenchel_gap(&self, v: f64, mu: f64) -> Option<Iv> {
        let g = self.cocontent_iv(v)?;
        let f = self.content_iv(mu)?;
        if f.lo == f64::INFINITY {
            return Some(Iv::pt(f64::INFINITY));
        }
        let r = g.add(f).sub(Iv::pt(v).mul(Iv::pt(mu)));
        Some(Iv::new(r.lo.max(0.0), r.hi))
    }
}

pub type EdgeFn = Arc<dyn EdgeFunction>;

/// One parameter of a family.
#[derive(Debug, Clone, Copy)]
pub struct ParamSpec {
    pub name: &'static str,
    pub default: Option<f64>,
    pub doc: &'static str,
}

/// A family that can be named in a `.model` card.
#[derive(Debug)]
pub struct FamilyDef {
    pub name: &'static str,
    pub aliases: &'static [&'static str],
    pub params: &'static [ParamSpec],
    /// Indices of the parameters the current is proportional to (scaled by
    /// the multiplier `m`).
    pub gains: &'static [usize],
    pub doc: &'static str,
    /// Builds the edge function from the parameter values, in the order of
    /// `params`; `Err` says which value is out of range and why.
    pub build: fn(&[f64]) -> Result<EdgeFn, String>,
}

/// Families available to `.model` cards. `pwl` is built from a table and is
/// handled by the elaborator.
pub static REGISTRY: &[&FamilyDef] = &[
    &linear::DEF,
    &power::DEF,
    &deadzone::DEF,
    &chua::DEF,
    &tunnel::DEF,
    &josephson::DEF,
    &tanh::DEF,
];

/// Looks a family up by name or alias (lower case).
pub fn lookup(name: &str) -> Option<&'static FamilyDef> {
    REGISTRY
        .iter()
        .copied()
        .find(|f| f.name == name || f.aliases.contains(&name))
}

/// Formats a number so that it parses back to the same f64 (for export).
pub fn num(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    let s = format!("{x:e}");
    // Prefer plain notation for short values.
    let plain = format!("{x}");
    if plain.len() <= s.len() && plain.parse::<f64>().ok() == Some(x) {
        plain
    } else {
        s
    }
}

/// Parenthesised number for embedding in expressions (negative values).
pub fn pnum(x: f64) -> String {
    let s = num(x);
    if x < 0.0 {
        format!("({s})")
    } else {
        s
    }
}

pub fn describe_params(family: &str, params: &[(&'static str, f64)]) -> String {
    let p: Vec<String> = params
        .iter()
        .map(|(k, v)| format!("{k}={}", num(*v)))
        .collect();
    format!("{family}({})", p.join(" "))
}

/// Sign, zero set and sector from facts about v·ψ(v) on each side.
pub fn sign_from(pos_side: i8, neg_side: i8, zero_elsewhere: bool) -> Sign {
    // pos_side: sign of ψ on v > 0 (1, -1, or 0 if identically zero there, 2 if mixed)
    match (pos_side, neg_side) {
        (0, 0) => Sign::Zero,
        (1, -1) if !zero_elsewhere => Sign::StrictlyPositive,
        (1, -1) | (1, 0) | (0, -1) => Sign::Positive,
        (-1, 1) if !zero_elsewhere => Sign::StrictlyNegative,
        (-1, 1) | (-1, 0) | (0, 1) => Sign::Negative,
        _ => Sign::Indefinite,
    }
}

/// Adaptive Gauss–Kronrod (7–15) integration of `f` on [a, b] to a relative
/// tolerance, used for cocontents of expression and table edges.
pub fn integrate(f: &dyn Fn(f64) -> f64, a: f64, b: f64, rel: f64) -> f64 {
    if a == b {
        return 0.0;
    }
    const XK: [f64; 8] = [
        0.991_455_371_120_812_6,
        0.949_107_912_342_758_5,
        0.864_864_423_359_769_1,
        0.741_531_185_599_394_4,
        0.586_087_235_467_691_1,
        0.405_845_151_377_397_2,
        0.207_784_955_007_898_5,
        0.0,
    ];
    const WK: [f64; 8] = [
        0.022_935_322_010_529_22,
        0.063_092_092_629_978_55,
        0.104_790_010_322_250_2,
        0.140_653_259_715_525_9,
        0.169_004_726_639_267_9,
        0.190_350_578_064_785_4,
        0.204_432_940_075_298_9,
        0.209_482_141_084_728_8,
    ];
    const WG: [f64; 4] = [
        0.129_484_966_168_869_7,
        0.279_705_391_489_276_7,
        0.381_830_050_505_118_9,
        0.417_959_183_673_469_4,
    ];
    fn gk(f: &dyn Fn(f64) -> f64, a: f64, b: f64) -> (f64, f64) {
        let c = 0.5 * (a + b);
        let h = 0.5 * (b - a);
        let fc = f(c);
        let mut k = WK[7] * fc;
        let mut g = WG[3] * fc;
        for j in 0..7 {
            let x = h * XK[j];
            let s = f(c - x) + f(c + x);
            k += WK[j] * s;
            if j % 2 == 1 {
                g += WG[j / 2] * s;
            }
        }
        (k * h, (k - g).abs() * h.abs())
    }
    #[allow(clippy::too_many_arguments)]
    fn rec(
        f: &dyn Fn(f64) -> f64,
        a: f64,
        b: f64,
        whole: f64,
        err: f64,
        tol: f64,
        depth: u32,
        budget: &mut u32,
    ) -> f64 {
        // `!(err > tol)` also stops on a NaN error estimate (an integrand that
        // overflows), which would otherwise subdivide 2^depth times.
        if !(err > tol)
            || depth == 0
            || *budget == 0
            || (b - a).abs() <= 1e-14 * (a.abs() + b.abs())
        {
            return whole;
        }
        *budget -= 1;
        let m = 0.5 * (a + b);
        let (l, el) = gk(f, a, m);
        let (r, er) = gk(f, m, b);
        rec(f, a, m, l, el, 0.5 * tol, depth - 1, budget)
            + rec(f, m, b, r, er, 0.5 * tol, depth - 1, budget)
    }
    let (whole, err) = gk(f, a, b);
    let tol = (rel * whole.abs()).max(1e-300);
    // At most this many subdivisions: smooth and piecewise-smooth integrands
    // need far fewer; a noisy one (floor(1e9·v)) would otherwise take 2^40.
    let mut budget = 20_000;
    rec(f, a, b, whole, err, tol, 40, &mut budget)
}

/// Solves ψ(v) = i for a monotone increasing ψ by bracketing and safeguarded
/// Newton/bisection. Returns `None` if `i` is outside the range reached.
pub fn invert_monotone(f: &dyn EdgeFunction, i: f64) -> Option<f64> {
    if !i.is_finite() {
        return None;
    }
    let f0 = f.eval(0.0);
    if f0 == i {
        return Some(0.0);
    }
    let dir = if i > f0 { 1.0 } else { -1.0 };
    let mut lo = 0.0f64;
    let mut hi = dir;
    let mut n = 0;
    while (f.eval(hi) - i) * dir < 0.0 {
        lo = hi;
        hi *= 4.0;
        n += 1;
        if n > 600 || !hi.is_finite() {
            return None;
        }
    }
    let (mut a, mut b) = if dir > 0.0 { (lo, hi) } else { (hi, lo) };
    let mut x = 0.5 * (a + b);
    for _ in 0..200 {
        let (y, d) = f.eval_slope(x);
        let r = y - i;
        if r == 0.0 {
            return Some(x);
        }
        if r > 0.0 {
            b = x;
        } else {
            a = x;
        }
        let mut nx = if d.is_finite() && d > 0.0 {
            x - r / d
        } else {
            f64::NAN
        };
        if !(nx > a && nx < b) {
            nx = 0.5 * (a + b);
        }
        if (b - a).abs() <= 4.0 * f64::EPSILON * (a.abs() + b.abs()) || nx == x {
            return Some(nx);
        }
        x = nx;
    }
    Some(x)
}

/// Classifies a function by sampling (for expressions): monotonicity, sign,
/// zero set, sector and unbounded slopes on a logarithmic grid ±[1e-9, 1e6].
pub fn sample_traits(f: &dyn Fn(f64) -> (f64, f64)) -> EdgeTraits {
    let mut grid = vec![0.0];
    let mut x = 1e-9f64;
    while x <= 1e6 {
        for m in [1.0, 1.5, 2.0, 3.0, 5.0, 7.0] {
            grid.push(x * m);
            grid.push(-x * m);
        }
        x *= 10.0;
    }
    grid.sort_by(f64::total_cmp);
    let vals: Vec<(f64, f64, f64)> = grid
        .iter()
        .map(|&v| {
            let (y, d) = f(v);
            (v, y, d)
        })
        .collect();
    let finite: Vec<&(f64, f64, f64)> = vals.iter().filter(|t| t.1.is_finite()).collect();
    // Exact zeros only: dead zones and clipped expressions produce exact 0.
    let tiny = 1e-300;
    let mut monotone = true;
    let mut strict = true;
    for w in finite.windows(2) {
        let dy = w[1].1 - w[0].1;
        if dy < -1e-12 * (w[0].1.abs() + w[1].1.abs()) {
            monotone = false;
        }
        if dy <= 0.0 {
            strict = false;
        }
    }
    let odd = finite.iter().all(|t| {
        let (y2, _) = f(-t.0);
        (t.1 + y2).abs() <= 1e-9 * (t.1.abs() + y2.abs()) + tiny
    });
    let side = |pos: bool| -> (i8, bool) {
        let mut s = 0i8;
        let mut zero = false;
        for t in finite
            .iter()
            .filter(|t| if pos { t.0 > 0.0 } else { t.0 < 0.0 })
        {
            let sg = if t.1 > tiny {
                1
            } else if t.1 < -tiny {
                -1
            } else {
                0
            };
            if sg == 0 {
                zero = true;
                continue;
            }
            if s == 0 {
                s = sg;
            } else if s != sg {
                return (2, zero);
            }
        }
        (s, zero)
    };
    let (ps, pz) = side(true);
    let (ns, nz) = side(false);
    let sign = sign_from(ps, ns, pz || nz);
    // Zero intervals.
    let mut intervals: Vec<(f64, f64)> = Vec::new();
    for t in &finite {
        if t.1.abs() <= tiny {
            match intervals.last_mut() {
                Some(last) if grid_next(&grid, last.1) == t.0 => last.1 = t.0,
                _ => intervals.push((t.0, t.0)),
            }
        }
    }
    let zeros = if intervals.len() == 1 && intervals[0] == (0.0, 0.0) {
        ZeroSet::Origin
    } else if intervals.len() == 1 && intervals[0].0 <= 0.0 && intervals[0].1 >= 0.0 {
        ZeroSet::Interval {
            lo: intervals[0].0,
            hi: intervals[0].1,
        }
    } else {
        ZeroSet::Sampled { intervals }
    };
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for t in finite.iter().filter(|t| t.0 != 0.0) {
        let r = t.1 / t.0;
        lo = lo.min(r);
        hi = hi.max(r);
    }
    let d_small = vals
        .iter()
        .filter(|t| t.0.abs() <= 1e-8)
        .map(|t| t.2.abs())
        .fold(0.0, f64::max);
    let d_one = vals
        .iter()
        .filter(|t| (t.0.abs() - 1.0).abs() < 1e-12)
        .map(|t| t.2.abs())
        .fold(0.0, f64::max);
    let singular = if !d_small.is_finite() || (d_small > 1e4 * d_one.max(1e-300) && d_small > 1e3) {
        vec![0.0]
    } else {
        vec![]
    };
    let big = finite
        .iter()
        .filter(|t| t.0.abs() >= 1e5)
        .collect::<Vec<_>>();
    let unbounded = monotone
        && big.iter().any(|t| {
            t.0 > 0.0
                && t.1
                    > 10.0
                        * finite
                            .iter()
                            .filter(|u| u.0 > 0.0 && u.0 <= 1e3)
                            .map(|u| u.1)
                            .fold(f64::NEG_INFINITY, f64::max)
                            .max(0.0)
        })
        && big.iter().any(|t| {
            t.0 < 0.0
                && t.1
                    < 10.0
                        * finite
                            .iter()
                            .filter(|u| u.0 < 0.0 && u.0 >= -1e3)
                            .map(|u| u.1)
                            .fold(f64::INFINITY, f64::min)
                            .min(0.0)
        });
    EdgeTraits {
        monotone,
        strictly_monotone: strict,
        odd,
        unbounded,
        sign,
        zeros,
        sector: (lo, hi),
        kinks: vec![],
        singular_slope: singular,
        exact: false,
    }
}

fn grid_next(grid: &[f64], x: f64) -> f64 {
    match grid.binary_search_by(|g| g.partial_cmp(&x).unwrap_or(std::cmp::Ordering::Less)) {
        Ok(i) => grid.get(i + 1).copied().unwrap_or(f64::NAN),
        Err(_) => f64::NAN,
    }
}

#[cfg(test)]
pub(crate) mod contract {
    //! Shared checks every family must pass: slope against a central
    //! difference, cocontent against quadrature, traits against sampling.
    use super::*;

    pub fn check(f: &dyn EdgeFunction, points: &[f64]) {
        for &v in points {
            let (y, d) = f.eval_slope(v);
            assert!(
                (y - f.eval(v)).abs() <= 1e-12 * y.abs().max(1e-300),
                "{}: eval_slope value at {v}",
                f.describe()
            );
            // Skip points where ψ is not smooth (kinks, v = 0 of power laws).
            if v == 0.0
                || f.traits().kinks.iter().any(|k| (k - v).abs() < 1e-6)
                || f.traits()
                    .singular_slope
                    .iter()
                    .any(|k| (k - v).abs() < 1e-3)
            {
                continue;
            }
            let h = 1e-6 * (1.0 + v.abs());
            let fd = (f.eval(v + h) - f.eval(v - h)) / (2.0 * h);
            // Central differences are accurate to O(h²)·ψ''' plus rounding.
            assert!(
                (fd - d).abs() <= 1e-5 * (1.0 + d.abs()),
                "{}: slope at {v}: {d} vs fd {fd}",
                f.describe()
            );
            let g = f.cocontent(v);
            let q = integrate(&|t| f.eval(t), 0.0, v, 1e-13);
            assert!(
                (g - q).abs() <= 1e-9 * (1.0 + q.abs()),
                "{}: cocontent at {v}: {g} vs quad {q}",
                f.describe()
            );
            if let Some(x) = f.inverse(y) {
                assert!(
                    (x - v).abs() <= 1e-9 * (1.0 + v.abs()),
                    "{}: inverse at {v}: {x}",
                    f.describe()
                );
            }
        }
        let t = f.traits();
        if f.family() != Family::Expr {
            let s = sample_traits(&|v| f.eval_slope(v));
            assert_eq!(t.monotone, s.monotone, "{}: monotone", f.describe());
            assert_eq!(t.odd, s.odd, "{}: odd", f.describe());
            assert_eq!(t.sign, s.sign, "{}: sign", f.describe());
        }
    }

    /// Checks the content against the cocontent: the enclosures contain the
    /// float values, the Fenchel–Young inequality G(v) + F(μ) ≥ v·μ holds on
    /// the grid `vs × mus`, equality holds at μ = ψ(v) (the conjugate pair),
    /// and the accurate gap agrees with the direct difference where that
    /// difference does not cancel.
    pub fn check_content(f: &dyn EdgeFunction, vs: &[f64], mus: &[f64]) {
        let name = f.describe();
        for &v in vs {
            let g = f.cocontent_iv(v).expect("content available");
            let gf = f.cocontent(v);
            assert!(
                // (the float G may itself be off by rounding: a pwl table's
                // is a difference of two running sums)
                g.lo <= gf + 1e-13 * (1.0 + gf.abs()) && gf - 1e-13 * (1.0 + gf.abs()) <= g.hi,
                "{name}: G({v}) = {gf} outside [{}, {}]",
                g.lo,
                g.hi
            );
            assert!(
                g.width() <= 1e-12 * (1.0 + gf.abs()),
                "{name}: G({v}) enclosure too wide"
            );
            // Conjugate pair: the gap at μ = ψ(v) is 0 up to rounding of ψ(v).
            let mu = f.eval(v);
            let fy = f.fenchel_gap(v, mu).unwrap();
            let fm = f.content(mu).unwrap();
            // The default gap carries rounding of G, F and v·μ, each O(ε) of
            // its size (a pwl table's F also sums μ·x_i at its breakpoints).
            let scale = (v * mu).abs() + gf.abs() + fm.abs() + 10.0 * mu.abs();
            assert!(
                fy.lo <= 1e-12 * scale + 1e-300 && fy.hi <= 1e-11 * scale + 1e-300,
                "{name}: gap at the pair ({v}, ψ(v) = {mu}) is [{}, {}]",
                fy.lo,
                fy.hi
            );
            assert!(
                (gf + fm - v * mu).abs() <= 1e-10 * (1.0 + scale),
                "{name}: G({v}) + F(ψ(v)) = {} ≠ v·ψ(v) = {}",
                gf + fm,
                v * mu
            );
            for &m in mus {
                let fm = f.content(m).unwrap();
                let fy = f.fenchel_gap(v, m).unwrap();
                assert!(
                    fy.lo >= 0.0 && fy.lo <= fy.hi,
                    "{name}: gap ({v}, {m}) = {fy:?}"
                );
                if fm.is_infinite() {
                    assert_eq!(
                        fy.hi,
                        f64::INFINITY,
                        "{name}: gap ({v}, {m}) finite outside the domain"
                    );
                    continue;
                }
                let direct = gf + fm - v * m;
                assert!(
                    direct >= -1e-10 * (1.0 + (v * m).abs() + gf.abs() + fm.abs()),
                    "{name}: Fenchel–Young fails at ({v}, {m}): {direct}"
                );
                let tol = 1e-10 * (1.0 + (v * m).abs() + gf.abs() + fm.abs());
                assert!(
                    fy.lo - tol <= direct && direct <= fy.hi + tol,
                    "{name}: gap ({v}, {m}) = [{}, {}], direct {direct}",
                    fy.lo,
                    fy.hi
                );
            }
        }
        // F is the supremum: no tension on a fine grid beats it.
        for &m in mus {
            let fm = f.content(m).unwrap();
            let best = (-4000..=4000)
                .map(|k| {
                    let v = k as f64 * 0.01;
                    m * v - f.cocontent(v)
                })
                .fold(f64::NEG_INFINITY, f64::max);
            assert!(
                best <= fm + 1e-9 * (1.0 + fm.abs()),
                "{name}: F({m}) = {fm} < {best}"
            );
            if fm.is_finite() && f.traits().unbounded {
                // ... and the grid comes close to it when the maximiser is
                // inside the grid (|ψ⁻¹(μ)| ≤ 40).
                if let Some(x) = invert_monotone(f, m).filter(|x| x.abs() < 39.0) {
                    let at = m * x - f.cocontent(x);
                    assert!(
                        (at - fm).abs() <= 1e-8 * (1.0 + fm.abs()),
                        "{name}: F({m}) = {fm}, μ·v − G(v) at ψ⁻¹ = {at}"
                    );
                }
            }
        }
    }
}
