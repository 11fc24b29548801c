//! Power-law edge ψ(v) = w·sgn(v)·|v|^α (the finite-time consensus protocol
//! of the paper's section V for 0 < α < 1). For α < 1 the slope is infinite
//! at v = 0; the inverse v = sgn(i)·|i/w|^{1/α} has a finite slope, which is
//! why solvers treat these edges in current-controlled form.

use super::interval::pow_iv;
use super::*;

#[derive(Debug, Clone)]
pub struct Power {
    pub w: f64,
    pub alpha: f64,
    traits: EdgeTraits,
}

impl Power {
    pub fn new(w: f64, alpha: f64) -> Result<Power, String> {
        if !(alpha > 0.0 && alpha.is_finite()) {
            return Err(format!(
                "alpha must be positive (got {})",
                super::num(alpha)
            ));
        }
        let s = if w > 0.0 {
            1
        } else if w < 0.0 {
            -1
        } else {
            0
        };
        let traits = EdgeTraits {
            monotone: w >= 0.0,
            strictly_monotone: w > 0.0,
            odd: true,
            unbounded: w > 0.0,
            sign: sign_from(s, -s, false),
            zeros: if w == 0.0 {
                ZeroSet::Everywhere
            } else {
                ZeroSet::Origin
            },
            sector: if alpha == 1.0 {
                (w, w)
            } else if w >= 0.0 {
                (0.0, if w == 0.0 { 0.0 } else { f64::INFINITY })
            } else {
                (f64::NEG_INFINITY, 0.0)
            },
            kinks: vec![],
            singular_slope: if alpha < 1.0 && w != 0.0 {
                vec![0.0]
            } else {
                vec![]
            },
            exact: true,
        };
        Ok(Power { w, alpha, traits })
    }
}

pub static DEF: FamilyDef = FamilyDef {
    name: "power",
    aliases: &["pow", "finite", "finitetime"],
    params: &[
        ParamSpec {
            name: "w",
            default: Some(1.0),
            doc: "gain; negative for a negative edge",
        },
        ParamSpec {
            name: "alpha",
            default: None,
            doc: "exponent α > 0 (0 < α < 1: finite-time protocol)",
        },
    ],
    doc: "ψ(v) = w·sgn(v)·|v|^α",
    gains: &[0],
    build: |p| Ok(Arc::new(Power::new(p[0], p[1])?)),
};

/// The power law's arithmetic, shared by the trait methods and by solvers
/// that hold (w, α) in flat arrays.
impl Power {
    #[inline]
    pub fn kernel_eval(w: f64, alpha: f64, v: f64) -> f64 {
        w * v.signum() * v.abs().powf(alpha) * if v == 0.0 { 0.0 } else { 1.0 }
    }
    #[inline]
    pub fn kernel_eval_slope(w: f64, alpha: f64, v: f64) -> (f64, f64) {
        let a = v.abs();
        if a == 0.0 {
            let d = if alpha < 1.0 {
                if w == 0.0 {
                    0.0
                } else {
                    f64::INFINITY * w.signum()
                }
            } else if alpha == 1.0 {
                w
            } else {
                0.0
            };
            return (0.0, d);
        }
        let p = a.powf(alpha);
        (w * v.signum() * p, w * alpha * p / a)
    }
    #[inline]
    pub fn kernel_cocontent(w: f64, alpha: f64, v: f64) -> f64 {
        w * v.abs().powf(alpha + 1.0) / (alpha + 1.0)
    }
    #[inline]
    pub fn kernel_inverse(w: f64, alpha: f64, i: f64) -> Option<f64> {
        if w == 0.0 {
            return None;
        }
        let r = i / w;
        Some(r.signum() * r.abs().powf(1.0 / alpha) * if r == 0.0 { 0.0 } else { 1.0 })
    }
}

impl EdgeFunction for Power {
    fn family(&self) -> Family {
        Family::Power
    }
    fn eval(&self, v: f64) -> f64 {
        Power::kernel_eval(self.w, self.alpha, v)
    }
    fn eval_slope(&self, v: f64) -> (f64, f64) {
        Power::kernel_eval_slope(self.w, self.alpha, v)
    }
    fn cocontent(&self, v: f64) -> f64 {
        Power::kernel_cocontent(self.w, self.alpha, v)
    }
    fn traits(&self) -> &EdgeTraits {
        &self.traits
    }
    fn inverse(&self, i: f64) -> Option<f64> {
        Power::kernel_inverse(self.w, self.alpha, i)
    }
    fn power_law(&self) -> Option<(f64, f64)> {
        Some((self.w, self.alpha))
    }
    /// w·|v|^β/β with β = α + 1 (β enclosed: α + 1 need not be a float).
    fn cocontent_iv(&self, v: f64) -> Option<Iv> {
        if self.w < 0.0 {
            return None;
        }
        let beta = Iv::pt(self.alpha).add(Iv::pt(1.0));
        Some(pow_iv(Iv::pt(v.abs()), beta).scale(self.w).div(beta))
    }
    /// F(μ) = (α/β)·|μ|·(|μ|/w)^{1/α}; for w = 0, 0 at μ = 0 and +∞ elsewhere.
    fn content_iv(&self, mu: f64) -> Option<Iv> {
        if self.w < 0.0 {
            return None;
        }
        if self.w == 0.0 {
            return Some(Iv::pt(if mu == 0.0 { 0.0 } else { f64::INFINITY }));
        }
        let a = Iv::pt(self.alpha);
        let beta = a.add(Iv::pt(1.0));
        let r = Iv::pt(mu.abs()).div(Iv::pt(self.w));
        let inv = Iv::pt(1.0).div(a);
        Some(a.div(beta).mul(Iv::pt(mu.abs())).mul(pow_iv(r, inv)))
    }
    /// For v and μ of one sign: with v_μ = ψ⁻¹(μ) and e = v/v_μ − 1, the gap
    /// is |μ|·v_μ·φ(e), φ(e) = ((1+e)^β − 1 − β·e)/β, summed as its binomial
    /// series when |e| ≤ 1/16 (no cancellation; the tail is bounded).
    fn fenchel_gap(&self, v: f64, mu: f64) -> Option<Iv> {
        if self.w <= 0.0 || v == 0.0 || mu == 0.0 || (v > 0.0) != (mu > 0.0) {
            return default_gap(self, v, mu);
        }
        let (v, mu) = (v.abs(), mu.abs());
        let a = Iv::pt(self.alpha);
        let beta = a.add(Iv::pt(1.0));
        let vmu = pow_iv(Iv::pt(mu).div(Iv::pt(self.w)), Iv::pt(1.0).div(a));
        if !(vmu.lo > 0.0) || !vmu.is_finite() {
            return default_gap(self, v, mu);
        }
        let q = Iv::pt(v).div(vmu);
        let e = q.sub(Iv::pt(1.0));
        let phi = if e.mag() <= 1.0 / 16.0 {
            binomial_phi(beta, e)
        } else {
            pow_iv(q, beta).sub(Iv::pt(1.0)).sub(beta.mul(e)).div(beta)
        };
        let r = Iv::pt(mu).mul(vmu).mul(phi);
        Some(Iv::new(r.lo.max(0.0), r.hi))
    }
    fn ngspice(&self, v: &str) -> String {
        format!("{}*pwr({v},{})", pnum(self.w), num(self.alpha))
    }
    fn describe(&self) -> String {
        describe_params("power", &self.params())
    }
    fn params(&self) -> Vec<(&'static str, f64)> {
        vec![("w", self.w), ("alpha", self.alpha)]
    }
}

/// The default Fenchel–Young gap G + F − v·μ (see [`EdgeFunction::fenchel_gap`]).
pub(crate) fn default_gap(f: &dyn EdgeFunction, v: f64, mu: f64) -> Option<Iv> {
    let g = f.cocontent_iv(v)?;
    let c = f.content_iv(mu)?;
    if c.lo == f64::INFINITY {
        return Some(Iv::pt(f64::INFINITY));
    }
    let r = g.add(c).sub(Iv::pt(v).mul(Iv::pt(mu)));
    Some(Iv::new(r.lo.max(0.0), r.hi))
}

/// φ(e) = Σ_{n≥2} c_n·eⁿ with c_2 = (β−1)/2, c_{n+1} = c_n·(β−n)/(n+1)
/// (the binomial series of ((1+e)^β − 1 − β·e)/β), for |e| ≤ 1/16. Once
/// n ≥ β the ratio of successive terms is at most |e| ≤ 1/16, so the tail
/// after the last term t is at most |t|·(1/16)/(1 − 1/16) = |t|/15; it is
/// added to the enclosure.
fn binomial_phi(beta: Iv, e: Iv) -> Iv {
    let mut c = beta.sub(Iv::pt(1.0)).div(Iv::pt(2.0));
    let mut en = e.sqr();
    let mut sum = c.mul(en);
    let first = sum.mag();
    let mut n = 2u32;
    loop {
        c = c
            .mul(beta.sub(Iv::pt(n as f64)))
            .div(Iv::pt((n + 1) as f64));
        en = en.mul(e);
        n += 1;
        let t = c.mul(en);
        sum = sum.add(t);
        let tail = t.mag() / 15.0;
        if (n as f64) >= beta.hi && (tail <= 1e-20 * first || n > 200) {
            let tail = tail.next_up();
            return Iv::new((sum.lo - tail).next_down(), (sum.hi + tail).next_up());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn contract() {
        for (w, a) in [(3.0, 0.4), (4.0, 0.2), (1.0, 1.0), (2.0, 1.5), (-1.0, 0.5)] {
            contract::check(
                &Power::new(w, a).unwrap(),
                &[-30.0, -1.0, -1e-3, 0.0, 1e-4, 0.7, 25.0],
            );
        }
        let p = Power::new(4.0, 0.2).unwrap();
        assert_eq!(p.eval_slope(0.0).1, f64::INFINITY);
        assert!(Power::new(1.0, 0.0).is_err());
    }
    #[test]
    fn content() {
        for (w, a) in [(3.0, 0.4), (4.0, 0.2), (1.0, 1.0), (2.0, 1.5), (0.5, 3.0)] {
            let p = Power::new(w, a).unwrap();
            contract::check_content(
                &p,
                &[-30.0, -1.0, -1e-3, 0.0, 1e-4, 0.7, 25.0],
                &[-5.0, -0.01, 0.0, 0.3, 4.0],
            );
        }
        assert!(Power::new(-1.0, 0.5).unwrap().content(1.0).is_none());
        // Near the conjugate pair the gap is second order: for v = v_μ(1+e),
        // gap ≈ |μ|·v_μ·(β−1)/2·e², here with e = 1e-9 about 1e-18 relative,
        // far below what G + F − vμ could resolve.
        let p = Power::new(3.0, 0.4).unwrap();
        let vmu = 2.0f64;
        let mu = p.eval(vmu);
        let v = vmu * (1.0 + 1e-9);
        let g = p.fenchel_gap(v, mu).unwrap();
        let want = mu * vmu * 0.2 * 1e-18;
        // The enclosure of v_μ (powf, widened by 4 ulp) is ~1e-15 wide, so e
        // is known to ~1e-6 relative and e² to ~2e-6: allow 1e-4. The direct
        // difference would carry an error of ~1e-16·v·μ, 100 times the gap.
        assert!(
            g.contains(want) || (g.mid() - want).abs() <= 1e-4 * want,
            "{g:?} vs {want}"
        );
        assert!(g.width() <= 1e-4 * want, "{g:?}");
    }
}
