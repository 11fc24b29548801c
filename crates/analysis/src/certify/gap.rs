//! Upper bounds of Fenchel–Young gaps over boxes, edge by edge
//! (docs/theory.md, "Certificates", "Rounding").
//!
//! Only upper bounds are needed: the sweep brackets and the duality gap of
//! an operating point use sup Σ FY_k, never its infimum. The power law,
//! which dominates the cost of `--certify` on the paper's networks, has a
//! kernel of its own: ψ⁻¹(μ) is enclosed once per point ([`Kernel::prepare`])
//! and shared by every bracket and step, and φ(e) is summed in plain floats
//! with an a-priori bound on its rounding error ([`phi_upper`]) instead of
//! interval arithmetic term by term.

use sncircuit_model::family::interval::{pow_iv, Iv};
use sncircuit_model::family::power::Power;
use sncircuit_model::family::{EdgeFunction, Family};

/// The unit roundoff of IEEE-754 binary64 with rounding to nearest, 2⁻⁵³.
const U: f64 = f64::EPSILON / 2.0;

/// An upper bound of the exact result of one rounded-to-nearest operation
/// whose computed result is `x`: the error is at most half an ulp of `x`
/// (or half the subnormal spacing), and the next float up is a full ulp
/// away. NaN stays NaN.
#[inline]
fn up(x: f64) -> f64 {
    x.next_up()
}

/// The lower counterpart of [`up`].
#[inline]
fn down(x: f64) -> f64 {
    x.next_down()
}

/// How the gap of one edge is bounded over a box.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Kernel {
    /// ψ(v) = w·sgn(v)·|v|^α with w > 0 and 2⁻²⁰ ≤ α ≤ 16: for v and μ of
    /// one sign, FY = |μ|·v_μ·φ(|v|/v_μ − 1) with v_μ = ψ⁻¹(|μ|).
    Power {
        /// The gain.
        w: f64,
        /// The exponent.
        alpha: f64,
        /// An enclosure of 1/α.
        inv_alpha: Iv,
        /// An enclosure of β = α + 1.
        beta: Iv,
        /// 1/(16·R) rounded down, R = max(1, (α+1)/3) ≥ |c_{n+1}/c_n|: the
        /// largest |e| for which the series of φ is summed (ratio ≤ 1/16).
        e_max: f64,
    },
    /// ψ(v) = w·v with w > 0: FY = (μ − w·v)²/(2w) bounded over the box at
    /// once.
    Linear {
        /// The conductance.
        w: f64,
    },
    /// Every other family: its own `fenchel_gap` at the box's corners.
    /// `odd` marks an odd monotone ψ, for which FY(0, 0) = F(0) = 0.
    Generic {
        /// ψ is odd (and monotone, as every certified edge is).
        odd: bool,
    },
}

impl Kernel {
    /// The kernel for an edge function that passed the certificate's checks
    /// (monotone, with a closed-form content).
    pub(crate) fn of(f: &dyn EdgeFunction) -> Kernel {
        if let Some((w, alpha)) = f.power_law() {
            if f.family() == Family::Power
                && w > 0.0
                && w.is_finite()
                && (2f64.powi(-20)..=16.0).contains(&alpha)
            {
                let a = Iv::pt(alpha);
                let beta = a.add(Iv::pt(1.0));
                let r = up(up(alpha + 1.0) / 3.0).max(1.0);
                return Kernel::Power {
                    w,
                    alpha,
                    inv_alpha: Iv::pt(1.0).div(a),
                    beta,
                    e_max: down(down(1.0 / 16.0) / r),
                };
            }
        }
        if f.family() == Family::Linear {
            let w = f.params()[0].1;
            if w > 0.0 && w.is_finite() {
                return Kernel::Linear { w };
            }
        }
        Kernel::Generic {
            odd: f.traits().odd,
        }
    }

    /// (ψ(v), ψ'(v)): the power law's from its parameters held here (the
    /// same arithmetic as the family's, without a call through the edge's
    /// pointer), every other family's from the family.
    #[inline]
    pub(crate) fn eval_slope(&self, f: &dyn EdgeFunction, v: f64) -> (f64, f64) {
        match *self {
            Kernel::Power { w, alpha, .. } => Power::kernel_eval_slope(w, alpha, v),
            Kernel::Linear { w } => (w * v, w),
            Kernel::Generic { .. } => f.eval_slope(v),
        }
    }

    /// The per-point data the kernel shares between brackets: for the power
    /// law an enclosure of v_μ = (|μ|/w)^{1/α} for every |μ| in the flow box
    /// `mu` when `mu` has one strict sign (NaN otherwise, which sends the
    /// box to the generic corners).
    ///
    /// The upper end is that of the enclosure of x_hi^p at the box's top,
    /// x_hi = |μ|_hi/w (one `powf`; x_hi itself enclosed in [x₁, x₂]). The
    /// lower end follows from monotonicity: for x ≥ x_lo (a lower bound of
    /// |μ|_lo/w) and p = 1/α, x^p ≥ x₁^p·(x_lo/x₁)^p and
    /// (x_lo/x₁)^p = exp(p·ln(x_lo/x₁)) ≥ 1 − p·(x₁ − x_lo)/x_lo, because
    /// ln r ≥ 1 − 1/r and eᵗ ≥ 1 + t.
    pub(crate) fn prepare(&self, mu: Iv) -> Iv {
        match *self {
            Kernel::Power { w, inv_alpha, .. } => {
                let (lo, hi) = if mu.lo > 0.0 {
                    (mu.lo, mu.hi)
                } else if mu.hi < 0.0 {
                    (-mu.hi, -mu.lo)
                } else {
                    return Iv::pt(f64::NAN);
                };
                let x_hi = Iv::pt(hi).div(Iv::pt(w));
                let top = pow_iv(x_hi, inv_alpha);
                let vmu = if lo == hi {
                    top
                } else {
                    let bot = pow_iv(Iv::pt(lo).div(Iv::pt(w)), inv_alpha);
                    Iv::new(bot.lo, top.hi)
                };
                if vmu.lo > 0.0 && vmu.hi.is_finite() {
                    vmu
                } else {
                    Iv::pt(f64::NAN)
                }
            }
            _ => Iv::pt(f64::NAN),
        }
    }

    /// An upper bound of FY(v, μ) = G(v) + F(μ) − v·μ over the box
    /// `v` × `mu` (+∞ when none is known). `vmu` is [`Kernel::prepare`]'s
    /// value for `mu`.
    pub(crate) fn gap_upper(&self, f: &dyn EdgeFunction, v: Iv, mu: Iv, vmu: Iv) -> f64 {
        let zero = Iv::pt(0.0);
        let r = match *self {
            // G(0) = 0 and F(0) = −min G = 0 for an odd monotone ψ (edges
            // that carry nothing, as in a dangling subtree).
            Kernel::Power { .. } | Kernel::Generic { odd: true } if v == zero && mu == zero => 0.0,
            Kernel::Power {
                alpha, beta, e_max, ..
            } if vmu.lo > 0.0 => {
                // One sign for both: FY is even in (v, μ) for an odd ψ.
                let (vl, vh, mh) = if mu.lo > 0.0 {
                    (v.lo, v.hi, mu.hi)
                } else {
                    (-v.hi, -v.lo, -mu.lo)
                };
                if vl > 0.0 && vh.is_finite() {
                    power_upper(alpha, beta, e_max, vl, vh, mh, vmu)
                } else {
                    corners(f, v, mu)
                }
            }
            Kernel::Power { .. } => corners(f, v, mu),
            Kernel::Linear { w } => {
                // (μ − w·v)² is convex, so the interval evaluation over the
                // box is its range (up to rounding, outward).
                let d = mu.sub(v.scale(w));
                d.sqr().div(Iv::pt(2.0 * w)).sup()
            }
            Kernel::Generic { .. } => corners(f, v, mu),
        };
        // A bound that is not a number proves nothing.
        if r >= 0.0 {
            r
        } else if r.is_nan() {
            f64::INFINITY
        } else {
            0.0
        }
    }
}

/// The power law's bound for 0 < vl ≤ vh and 0 < μ ≤ mh with
/// v_μ ∈ `vmu` for every μ of the box: with q = v/v_μ ∈ [vl/v_μ,hi,
/// vh/v_μ,lo] and e = q − 1, FY = μ·v_μ·φ(e) ≤ mh·v_μ,hi·max φ(e), and φ is
/// convex with its minimum 0 at e = 0, so its maximum over e's enclosure is
/// at an end.
fn power_upper(alpha: f64, beta: Iv, e_max: f64, vl: f64, vh: f64, mh: f64, vmu: Iv) -> f64 {
    let q_lo = down(vl / vmu.hi);
    let q_hi = up(vh / vmu.lo);
    // q − 1 is exact for q ∈ [1/2, 2] (Sterbenz); outward otherwise.
    let e_lo = if (0.5..=2.0).contains(&q_lo) {
        q_lo - 1.0
    } else {
        down(q_lo - 1.0)
    };
    let e_hi = if (0.5..=2.0).contains(&q_hi) {
        q_hi - 1.0
    } else {
        up(q_hi - 1.0)
    };
    let phi_at = |e: f64| -> f64 {
        if e.abs() <= e_max {
            if let Some(p) = phi_upper(alpha, e) {
                return p;
            }
        }
        // Outside the series' range: the closed form in intervals.
        let ei = Iv::pt(e);
        let q = Iv::pt(1.0).add(ei);
        pow_iv(q.nonneg(), beta)
            .sub(Iv::pt(1.0))
            .sub(beta.mul(ei))
            .div(beta)
            .sup()
    };
    let phi = if e_lo >= 0.0 {
        phi_at(e_hi)
    } else if e_hi <= 0.0 {
        phi_at(e_lo)
    } else {
        phi_at(e_lo).max(phi_at(e_hi))
    };
    up(up(mh * vmu.hi) * phi.max(0.0))
}

/// The smallest magnitude of a computed product or quotient in
/// [`phi_upper`]: above it, no operation underflowed.
const TINY: f64 = 9.332636185032189e-302; // 2⁻¹⁰⁰⁰

/// 1/k rounded to nearest, for k < 66: [`phi_upper`] multiplies by these
/// instead of dividing (each carries one rounding, counted there).
const RECIP: [f64; 66] = {
    let mut r = [0.0; 66];
    let mut k = 1;
    while k < 66 {
        r[k] = 1.0 / k as f64;
        k += 1;
    }
    r
};

/// An upper bound of φ(e) = ((1+e)^β − 1 − β·e)/β, β = α + 1, at the float
/// `e`, for |e|·R ≤ 1/16 (R = max(1, (α+1)/3); the caller checks) and
/// 2⁻²⁰ ≤ α ≤ 16. None if an operation underflowed (the caller then uses
/// intervals).
///
/// φ(e) = Σ_{n≥2} c_n·eⁿ, c₂ = α/2, c_{n+1} = c_n·(α − (n−1))/(n+1). The
/// ratio |c_{n+1}/c_n| = |α+1−n|/(n+1) is at most R, so the terms fall by
/// ρ = R·|e| ≤ 1/16 and the tail after term N is at most |t_N|·ρ/(1−ρ) ≤
/// |t_N|/15. In floats each coefficient step carries four roundings (the
/// subtraction, two products and the rounded 1/(n+1)), eⁿ carries n − 1
/// and the term's product one, so t̂_n = t_n(1+θ_n) with |θ_n| ≤ γ_{5N},
/// γ_k = k·u/(1 − k·u); the recursive sum of the N − 1 terms adds at most
/// γ_N·Σ|t̂_n|. With A = Σ|t̂_n| (its computed value Â ≥ A(1 − γ_N)):
///
/// ```text
///   |ŝ − Σ_{n≤N} t_n| ≤ (γ_N + γ_{5N}/(1 − γ_{5N}))·A ≤ 6.01·N·u·Â,
///   φ(e) ≤ ŝ + 6.01·N·u·Â + |t̂_N|/14.
/// ```
///
/// (N ≤ 64, so 6N·u < 5e-14 and every γ is within 1e-13 of k·u.)
pub(crate) fn phi_upper(alpha: f64, e: f64) -> Option<f64> {
    let a = e.abs();
    if a == 0.0 {
        return Some(0.0);
    }
    if a < 7.888609052210118e-31 {
        // |e| < 2⁻¹⁰⁰: φ ≤ (α/2)·e²·(16/15) < α·e² (the tail argument
        // above), with outward rounding; e² may underflow, and `up` of a
        // rounded product still bounds it.
        return Some(up(alpha * up(a * a)));
    }
    let mut c = alpha * 0.5; // exact: α ≥ 2⁻²⁰
    let mut en = e * e;
    if en < TINY {
        return None;
    }
    let mut t = c * en;
    if t.abs() < TINY {
        return None;
    }
    let first = t.abs();
    let stop = first * 8.673617379884035e-19; // 2⁻⁶⁰
    let mut s = t;
    let mut abs_sum = first;
    let mut n = 2u32;
    while t.abs() > stop && n < 64 {
        // c_{n+1} = c_n·(α − (n−1))/(n+1); α − (n−1) = 0 exactly only when
        // α = n − 1, and then every later coefficient is 0.
        let an = alpha - f64::from(n - 1);
        if an == 0.0 {
            // The series is finite: no tail.
            let err = up(6.01 * f64::from(n) * U * abs_sum);
            return Some(up(s + err).max(0.0));
        }
        let p = c * an;
        if p.abs() < TINY {
            return None;
        }
        c = p * RECIP[n as usize + 1];
        en *= e;
        if c.abs() < TINY || en.abs() < TINY {
            return None;
        }
        t = c * en;
        if t.abs() < TINY {
            return None;
        }
        s += t;
        abs_sum += t.abs();
        n += 1;
    }
    let k = 6.01 * f64::from(n) * U;
    let err = up(up(k * abs_sum) + up(t.abs() / 14.0));
    Some(up(s + err).max(0.0))
}

/// sup FY over the box from the family's own `fenchel_gap` at the corners.
/// FY is convex in each argument, so the maximum over a box is at a corner;
/// where ψ stays on one side of μ over the whole box, FY is monotone in each
/// argument and one corner is enough (μ > ψ(v) everywhere makes FY
/// decreasing in v and increasing in μ). The test allows 8 ulps of error
/// in ψ.
fn corners(f: &dyn EdgeFunction, v: Iv, mu: Iv) -> f64 {
    let (p_lo, p_hi) = (f.eval(v.lo), f.eval(v.hi));
    let marg = |x: f64| 8.0 * f64::EPSILON * x.abs();
    let (vl, vh, ml, mh) = (v.lo, v.hi, mu.lo, mu.hi);
    let (vv, mm): ([f64; 2], [f64; 2]);
    let (nv, nm);
    if p_hi + marg(p_hi) < ml {
        (vv, mm, nv, nm) = ([vl, vl], [mh, mh], 1, 1);
    } else if p_lo - marg(p_lo) > mh {
        (vv, mm, nv, nm) = ([vh, vh], [ml, ml], 1, 1);
    } else {
        vv = [vl, vh];
        mm = [ml, mh];
        nv = if vl == vh { 1 } else { 2 };
        nm = if ml == mh { 1 } else { 2 };
    }
    let mut hi = 0.0f64;
    for &a in &vv[..nv] {
        for &b in &mm[..nm] {
            let g = f.fenchel_gap(a, b).unwrap_or(Iv::pt(f64::INFINITY));
            hi = hi.max(g.sup());
        }
    }
    hi
}

/// An upper bound of the exact sum of the non-negative floats `terms`
/// (+∞ among them gives +∞): the recursive float sum ŝ is within
/// γ_{m−1}·Σ of the exact Σ, so Σ ≤ ŝ/(1 − γ_{m−1}) ≤ ŝ·(1 + 2.01·m·u)
/// for m·u ≤ 10⁻³.
pub(crate) fn sum_upper(s: f64, m: usize) -> f64 {
    let m = m as f64;
    if m * U > 1e-3 {
        return f64::INFINITY;
    }
    up(s * up(1.0 + 2.01 * m * U))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// φ(e) from its closed form in f64, where it cancels little
    /// (|e| ≥ 1e-3: about 1e-13 relative), as a comparison only.
    fn phi_closed(alpha: f64, e: f64) -> f64 {
        let b = alpha + 1.0;
        (((1.0 + e).powf(b) - 1.0) - b * e) / b
    }

    #[test]
    fn phi_upper_bounds_the_series_and_is_tight() {
        // Reference: the same series in intervals (the family's own gap
        // routine goes through it), and the closed form where it does not
        // cancel. Tolerance: the bound is above φ and within 1e-12 relative
        // (its rounding allowance is ~5·N·u ≈ 1e-14, the tail 2⁻⁶⁰).
        for alpha in [
            2f64.powi(-20),
            0.2,
            0.4,
            0.5655,
            1.0,
            1.5,
            2.0,
            3.0,
            7.3,
            16.0,
        ] {
            let r = ((alpha + 1.0) / 3.0).max(1.0);
            for e in [
                1e-300f64, -1e-40, 1e-20, -3e-9, 1e-6, -2.5e-4, 1e-3, -0.01, 0.03,
            ] {
                if e.abs() * r > 1.0 / 16.0 {
                    continue;
                }
                let p = phi_upper(alpha, e).expect("no underflow here");
                // The family's gap at v = v_μ(1 + e) for w = 1, μ = 1 is
                // exactly φ(e) (v_μ = 1), in interval arithmetic.
                let f = Power::new(1.0, alpha).unwrap();
                let g = f.fenchel_gap(1.0 + e, 1.0).unwrap();
                assert!(p >= 0.0, "α = {alpha}, e = {e}: {p}");
                // (For a tiny α the closed form cancels: φ ≈ α·e²/2 out of
                // terms of size e.)
                if e.abs() >= 1e-3 && alpha >= 0.1 {
                    let c = phi_closed(alpha, e);
                    assert!(
                        p >= c * (1.0 - 1e-9) && p <= c * (1.0 + 1e-9),
                        "α = {alpha}, e = {e}: {p} vs closed form {c}"
                    );
                }
                if e.abs() >= 1e-6 {
                    // The float 1 + e is within half an ulp (1.1e-16) of
                    // the real 1 + e, and v_μ = 1 is enclosed to ~1e-15
                    // (wider for a large 1/α), so e is known to ~1e-9
                    // relative here and φ ∝ e² to ~2e-9: 1e-6, or the
                    // reference's own width, is far above that.
                    let m = g.mid();
                    assert!(
                        p >= g.lo && (p - m).abs() <= (1e-6 * m).max(g.width()),
                        "α = {alpha}, e = {e}: {p} vs {g:?}"
                    );
                }
            }
        }
        // Exact cases: α = 1 gives φ = e²/2 (the series stops at c₃ = 0).
        let p = phi_upper(1.0, 0.5f64.powi(10)).unwrap();
        let exact = 0.5 * 0.5f64.powi(20);
        assert!(p >= exact && p <= exact * (1.0 + 1e-13), "{p} vs {exact}");
    }

    #[test]
    fn power_kernel_bounds_the_gap_over_boxes() {
        // Against the family's own corner evaluation (interval arithmetic):
        // the kernel's bound must be ≥ every corner's enclosure's lower end
        // (it bounds the same exact quantity from above) and within 1e-9
        // relative of the corners' sup (the only differences are a few ulps
        // in the enclosures of v_μ and e).
        let f = Power::new(3.0, 0.4).unwrap();
        let k = Kernel::of(&f);
        for (v0, mu0) in [
            (2.0, 3.0 * 2f64.powf(0.4) * (1.0 + 1e-6)),
            (-5.0, -5.0),
            (0.3, 1.2),
        ] {
            let v = Iv::new(v0 * (1.0 - 1e-15), v0 * (1.0 + 1e-15));
            let v = Iv::new(v.lo.min(v.hi), v.lo.max(v.hi));
            let mu = Iv::new(mu0 * (1.0 - 1e-15), mu0 * (1.0 + 1e-15));
            let mu = Iv::new(mu.lo.min(mu.hi), mu.lo.max(mu.hi));
            let b = k.gap_upper(&f, v, mu, k.prepare(mu));
            let mut sup: f64 = 0.0;
            for a in [v.lo, v.hi] {
                for m in [mu.lo, mu.hi] {
                    let g = f.fenchel_gap(a, m).unwrap();
                    assert!(b >= g.lo, "({a}, {m}): {b} below {g:?}");
                    sup = sup.max(g.hi);
                }
            }
            assert!(
                (b - sup).abs() <= 1e-9 * sup.max(1e-300),
                "({v0}, {mu0}): kernel {b} vs corners {sup}"
            );
        }
    }
}
