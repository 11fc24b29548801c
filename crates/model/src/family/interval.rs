//! A small interval type with outward rounding, for certificates.
//!
//! Every operation returns an interval that contains the exact result of the
//! operation on any reals in its operands. `+ − × ÷ √` are correctly rounded
//! in IEEE-754, so widening the rounded endpoints by one ulp outward is
//! enough. Library functions (`exp`, `ln`, `powf`, `tanh`, …) are widened by
//! [`LIBM_ULPS`] ulps, a generous margin over the maximum errors documented
//! for glibc on x86-64 (≤ 2 ulp for these functions). That margin is the one
//! assumption the certificates rest on besides IEEE-754 arithmetic.

/// Ulps by which results of library functions are widened.
pub const LIBM_ULPS: u32 = 4;

/// A closed interval [lo, hi]; `lo = −∞` or `hi = +∞` are allowed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Iv {
    pub lo: f64,
    pub hi: f64,
}

fn up(x: f64) -> f64 {
    if x.is_nan() {
        f64::NAN
    } else {
        x.next_up()
    }
}

fn down(x: f64) -> f64 {
    if x.is_nan() {
        f64::NAN
    } else {
        x.next_down()
    }
}

/// The rounding error of a + b (Knuth's TwoSum): s + err = a + b exactly.
fn two_sum_err(a: f64, b: f64, s: f64) -> f64 {
    let bb = s - a;
    (a - (s - bb)) + (b - bb)
}

/// A float ≥ a + b (exact), as tight as the sign of the rounding error allows.
fn sum_up(a: f64, b: f64) -> f64 {
    let s = a + b;
    if !s.is_finite() {
        return if s.is_nan() && (a == f64::INFINITY || b == f64::INFINITY) {
            f64::INFINITY
        } else {
            s
        };
    }
    if two_sum_err(a, b, s) > 0.0 {
        up(s)
    } else {
        s
    }
}

/// A float ≤ a + b (exact).
fn sum_down(a: f64, b: f64) -> f64 {
    let s = a + b;
    if !s.is_finite() {
        return if s.is_nan() && (a == f64::NEG_INFINITY || b == f64::NEG_INFINITY) {
            f64::NEG_INFINITY
        } else {
            s
        };
    }
    if two_sum_err(a, b, s) < 0.0 {
        down(s)
    } else {
        s
    }
}

fn up_n(mut x: f64, n: u32) -> f64 {
    for _ in 0..n {
        x = up(x);
    }
    x
}

fn down_n(mut x: f64, n: u32) -> f64 {
    for _ in 0..n {
        x = down(x);
    }
    x
}

// Named methods rather than operator traits: every operation rounds
// outward, and that should be visible at the call site.
#[allow(clippy::should_implement_trait)]
impl Iv {
    /// The exact float `x` as a point interval.
    pub fn pt(x: f64) -> Iv {
        Iv { lo: x, hi: x }
    }
    pub fn new(lo: f64, hi: f64) -> Iv {
        Iv { lo, hi }
    }
    /// Everything: the answer when nothing is known.
    pub fn entire() -> Iv {
        Iv {
            lo: f64::NEG_INFINITY,
            hi: f64::INFINITY,
        }
    }
    pub fn is_finite(self) -> bool {
        self.lo.is_finite() && self.hi.is_finite()
    }
    /// Neither endpoint is NaN (a NaN interval contains nothing provable).
    pub fn is_valid(self) -> bool {
        !(self.lo.is_nan() || self.hi.is_nan()) && self.lo <= self.hi
    }
    pub fn mid(self) -> f64 {
        0.5 * self.lo + 0.5 * self.hi
    }
    pub fn width(self) -> f64 {
        self.hi - self.lo
    }
    pub fn contains(self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }
    pub fn hull(self, o: Iv) -> Iv {
        Iv::new(self.lo.min(o.lo), self.hi.max(o.hi))
    }
    /// The part at or above 0, for quantities known to be non-negative
    /// (outward rounding of an exact 0 gives −5e-324).
    pub fn nonneg(self) -> Iv {
        Iv::new(self.lo.max(0.0), self.hi.max(0.0))
    }
    /// max |x| over the interval.
    pub fn mag(self) -> f64 {
        self.lo.abs().max(self.hi.abs())
    }
    /// Strictly positive.
    pub fn pos(self) -> bool {
        self.lo > 0.0
    }
    /// Strictly negative.
    pub fn neg_def(self) -> bool {
        self.hi < 0.0
    }
    pub fn add(self, o: Iv) -> Iv {
        Iv::new(sum_down(self.lo, o.lo), sum_up(self.hi, o.hi))
    }
    pub fn sub(self, o: Iv) -> Iv {
        Iv::new(sum_down(self.lo, -o.hi), sum_up(self.hi, -o.lo))
    }
    pub fn neg(self) -> Iv {
        Iv::new(-self.hi, -self.lo)
    }
    pub fn mul(self, o: Iv) -> Iv {
        if self.lo >= 0.0 && o.lo >= 0.0 && self.hi.is_finite() && o.hi.is_finite() {
            // Both non-negative (the common case): two products.
            let (lo, hi) = (self.lo * o.lo, self.hi * o.hi);
            let elo = self.lo.mul_add(o.lo, -lo);
            let ehi = self.hi.mul_add(o.hi, -hi);
            return Iv::new(
                if elo < 0.0 { down(lo) } else { lo },
                if ehi > 0.0 { up(hi) } else { hi },
            );
        }
        let c = [
            self.lo * o.lo,
            self.lo * o.hi,
            self.hi * o.lo,
            self.hi * o.hi,
        ];
        // 0·∞ is NaN: it only arises for unbounded operands, where the
        // product is taken as 0 for that corner (the limit along the box).
        let c = c.map(|x| if x.is_nan() { 0.0 } else { x });
        let lo = c.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = c.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if self.lo == self.hi && o.lo == o.hi && lo.is_finite() {
            // A product of two floats: its rounding error is exactly
            // fma(a, b, −p), so the enclosure is one-sided or a point.
            let e = self.lo.mul_add(o.lo, -lo);
            return if e == 0.0 {
                Iv::pt(lo)
            } else if e > 0.0 {
                Iv::new(lo, up(lo))
            } else {
                Iv::new(down(lo), lo)
            };
        }
        Iv::new(down(lo), up(hi))
    }
    /// Multiplication by an exact float.
    pub fn scale(self, k: f64) -> Iv {
        self.mul(Iv::pt(k))
    }
    /// Division; an interval divisor containing 0 gives the entire line.
    pub fn div(self, o: Iv) -> Iv {
        if o.lo <= 0.0 && o.hi >= 0.0 {
            return Iv::entire();
        }
        let c = [
            self.lo / o.lo,
            self.lo / o.hi,
            self.hi / o.lo,
            self.hi / o.hi,
        ];
        let lo = c.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = c.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Iv::new(down(lo), up(hi))
    }
    pub fn sqr(self) -> Iv {
        let (a, b) = (self.lo.abs(), self.hi.abs());
        let hi = up(a.max(b) * a.max(b));
        let lo = if self.lo <= 0.0 && self.hi >= 0.0 {
            0.0
        } else {
            down(a.min(b) * a.min(b)).max(0.0)
        };
        Iv::new(lo, hi)
    }
    pub fn abs(self) -> Iv {
        if self.lo >= 0.0 {
            self
        } else if self.hi <= 0.0 {
            self.neg()
        } else {
            Iv::new(0.0, self.mag())
        }
    }
    /// Integer power (n ≥ 0) by repeated multiplication.
    pub fn powi(self, n: u32) -> Iv {
        let mut r = Iv::pt(1.0);
        for _ in 0..n {
            r = r.mul(self);
        }
        r
    }
    /// Applies a non-decreasing library function endpoint-wise.
    fn mono_inc(self, f: impl Fn(f64) -> f64) -> Iv {
        Iv::new(down_n(f(self.lo), LIBM_ULPS), up_n(f(self.hi), LIBM_ULPS))
    }
    pub fn exp(self) -> Iv {
        let r = self.mono_inc(f64::exp);
        Iv::new(r.lo.max(0.0), r.hi)
    }
    pub fn exp_m1(self) -> Iv {
        let r = self.mono_inc(f64::exp_m1);
        Iv::new(r.lo.max(-1.0), r.hi)
    }
    /// ln on the positive part (an interval reaching ≤ 0 gives −∞ below).
    pub fn ln(self) -> Iv {
        let lo = if self.lo > 0.0 {
            down_n(self.lo.ln(), LIBM_ULPS)
        } else {
            f64::NEG_INFINITY
        };
        let hi = if self.hi > 0.0 {
            up_n(self.hi.ln(), LIBM_ULPS)
        } else {
            f64::NAN
        };
        Iv::new(lo, hi)
    }
    /// ln(1 + x) for x > −1.
    pub fn ln_1p(self) -> Iv {
        let lo = if self.lo > -1.0 {
            down_n(self.lo.ln_1p(), LIBM_ULPS)
        } else {
            f64::NEG_INFINITY
        };
        let hi = if self.hi > -1.0 {
            up_n(self.hi.ln_1p(), LIBM_ULPS)
        } else {
            f64::NAN
        };
        Iv::new(lo, hi)
    }
    pub fn tanh(self) -> Iv {
        let r = self.mono_inc(f64::tanh);
        Iv::new(r.lo.max(-1.0), r.hi.min(1.0))
    }
    pub fn sinh(self) -> Iv {
        self.mono_inc(f64::sinh)
    }
    /// atanh on (−1, 1); endpoints at or beyond ±1 give ±∞.
    pub fn atanh(self) -> Iv {
        let f = |x: f64| {
            if x <= -1.0 {
                f64::NEG_INFINITY
            } else if x >= 1.0 {
                f64::INFINITY
            } else {
                x.atanh()
            }
        };
        self.mono_inc(f)
    }
    /// x^p for x ≥ 0 (the non-negative part of the interval) and p > 0.
    pub fn powf_pos(self, p: f64) -> Iv {
        let lo = self.lo.max(0.0);
        let hi = self.hi.max(0.0);
        let f = |x: f64| if x == 0.0 { 0.0 } else { x.powf(p) };
        let r = Iv::new(down_n(f(lo), LIBM_ULPS), up_n(f(hi), LIBM_ULPS));
        Iv::new(r.lo.max(0.0), r.hi)
    }
    /// Upper endpoint, NaN mapped to +∞ (an upper bound that is not a number
    /// proves nothing, so it must not look small).
    pub fn sup(self) -> f64 {
        if self.hi.is_nan() {
            f64::INFINITY
        } else {
            self.hi
        }
    }
    /// Lower endpoint, NaN mapped to −∞.
    pub fn inf(self) -> f64 {
        if self.lo.is_nan() {
            f64::NEG_INFINITY
        } else {
            self.lo
        }
    }
}

/// The enclosure of an exact real constant given by its nearest float `c`.
pub fn constant(c: f64) -> Iv {
    Iv::new(c.next_down(), c.next_up())
}

/// x^p for x ≥ 0 and an interval exponent p > 0 (x^p is monotone in x, and
/// in p on each side of x = 1, so the corners bound it).
///
/// Narrow positive intervals (the usual case) take one `powf`: with
/// c = x_hi^{p_hi}, every x^p in the box is c·exp(s) with
/// |s| ≤ p_hi·ln(x_hi/x_lo) + |ln x|·(p_hi − p_lo), and
/// ln(x_hi/x_lo) ≤ (x_hi − x_lo)/x_lo, |ln x| ≤ (|binary exponent| + 1)·ln 2.
pub fn pow_iv(x: Iv, p: Iv) -> Iv {
    if x.lo > 0.0 && x.hi.is_finite() && p.lo > 0.0 && p.hi.is_finite() && x.hi <= x.lo * 1.0000001
    {
        let c = x.hi.powf(p.hi);
        if c.is_finite() && c > 1e-290 {
            let e2 = ((x.hi.to_bits() >> 52) & 0x7ff) as i64 - 1023;
            let lnx = ((e2.unsigned_abs() + 1) as f64) * (std::f64::consts::LN_2 * (1.0 + 1e-15));
            let s = p.hi * (x.hi - x.lo) / x.lo + lnx * (p.hi - p.lo);
            // |exp(±s) − 1| ≤ s·(1 + s) for s ≤ 1e-6; then 8 ulps for powf
            // and the arithmetic here.
            let rel = s * (1.0 + 1e-6) + 8.0 * f64::EPSILON;
            return Iv::new((c * (1.0 - rel)).next_down(), (c * (1.0 + rel)).next_up());
        }
    }
    let a = x.powf_pos(p.lo);
    let b = x.powf_pos(p.hi);
    a.hull(b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encloses_exact_results() {
        // 0.1 + 0.2 is not 0.3 in floats; the enclosure of the exact sum of
        // the two floats must contain their exactly computed sum, which lies
        // strictly between the neighbours of the rounded result.
        let s = Iv::pt(0.1).add(Iv::pt(0.2));
        assert!(s.lo <= 0.1 + 0.2 && 0.1 + 0.2 <= s.hi && s.lo < s.hi);
        // Exact sums and products stay points.
        assert_eq!(Iv::pt(0.5).add(Iv::pt(0.25)), Iv::pt(0.75));
        assert_eq!(Iv::pt(3.0).mul(Iv::pt(-7.0)), Iv::pt(-21.0));
        let p = Iv::pt(0.1).mul(Iv::pt(0.1));
        assert!(p.lo < p.hi && p.width() <= 2.0 * f64::EPSILON * 0.01);
        // (1/3)·3 encloses 1.
        let t = Iv::pt(1.0).div(Iv::pt(3.0)).scale(3.0);
        assert!(t.contains(1.0));
        assert!(Iv::pt(2.0).ln().contains(std::f64::consts::LN_2));
        assert!(Iv::pt(2.0).powf_pos(0.5).contains(std::f64::consts::SQRT_2));
        // The one-powf path against the four corners.
        for (x, p) in [(3.7, 0.4), (1e-5, 2.5), (123456.0, 1.0 / 0.3), (0.999, 5.0)] {
            let xi = Iv::new(x, x * (1.0 + 4.0 * f64::EPSILON));
            let pi = Iv::pt(1.0).div(Iv::pt(1.0 / p));
            let fast = pow_iv(xi, pi);
            let slow = xi.powf_pos(pi.lo).hull(xi.powf_pos(pi.hi));
            assert!(
                fast.lo <= slow.lo && slow.hi <= fast.hi,
                "{x}^{p}: {fast:?} ⊉ {slow:?}"
            );
            assert!(
                fast.width() <= 256.0 * f64::EPSILON * fast.hi,
                "{x}^{p}: {fast:?}"
            );
        }
        assert!(Iv::pt(-0.5).sqr().contains(0.25));
        assert_eq!(Iv::new(-1.0, 2.0).sqr().lo, 0.0);
        assert_eq!(Iv::pt(1.0).div(Iv::new(-1.0, 1.0)), Iv::entire());
        assert!(Iv::pt(0.5).atanh().contains(0.5f64.atanh()));
        assert_eq!(Iv::pt(1.0).atanh().hi, f64::INFINITY);
    }
}
