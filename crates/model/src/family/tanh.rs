//! Saturating edge ψ(v) = is·tanh(v/vs): strictly positive and monotone but
//! bounded (so not input strictly passive, and not onto).

use super::interval::constant;
use super::*;

#[derive(Debug, Clone)]
pub struct Tanh {
    pub is: f64,
    pub vs: f64,
    traits: EdgeTraits,
}

impl Tanh {
    pub fn new(is: f64, vs: f64) -> Result<Tanh, String> {
        if !(vs > 0.0 && vs.is_finite()) {
            return Err(format!("vs must be positive (got {})", super::num(vs)));
        }
        let s = if is > 0.0 {
            1
        } else if is < 0.0 {
            -1
        } else {
            0
        };
        let g = is / vs;
        let traits = EdgeTraits {
            monotone: is >= 0.0,
            strictly_monotone: is > 0.0,
            odd: true,
            unbounded: false,
            sign: sign_from(s, -s, false),
            zeros: if is == 0.0 {
                ZeroSet::Everywhere
            } else {
                ZeroSet::Origin
            },
            sector: if g >= 0.0 { (0.0, g) } else { (g, 0.0) },
            kinks: vec![],
            singular_slope: vec![],
            exact: true,
        };
        Ok(Tanh { is, vs, traits })
    }
}

pub static DEF: FamilyDef = FamilyDef {
    name: "tanh",
    aliases: &["sat", "saturation"],
    params: &[
        ParamSpec {
            name: "is",
            default: Some(1.0),
            doc: "saturation current",
        },
        ParamSpec {
            name: "vs",
            default: Some(1.0),
            doc: "tension scale > 0 (slope at 0 is is/vs)",
        },
    ],
    doc: "ψ(v) = is·tanh(v/vs)",
    gains: &[0],
    build: |p| Ok(Arc::new(Tanh::new(p[0], p[1])?)),
};

impl EdgeFunction for Tanh {
    fn family(&self) -> Family {
        Family::Tanh
    }
    fn eval(&self, v: f64) -> f64 {
        self.is * (v / self.vs).tanh()
    }
    fn eval_slope(&self, v: f64) -> (f64, f64) {
        let t = (v / self.vs).tanh();
        (self.is * t, self.is * (1.0 - t * t) / self.vs)
    }
    fn cocontent(&self, v: f64) -> f64 {
        // is·vs·ln cosh(x), computed without overflow.
        let x = (v / self.vs).abs();
        let b = x + (-2.0 * x).exp().ln_1p() - std::f64::consts::LN_2;
        let r = self.is * self.vs * b;
        if r.is_finite() {
            r
        } else {
            // is·vs overflows (vs = 1e308): the value itself is small
            // (≈ is·v²/(2·vs)), and at v = 0 it is 0, not inf·0 = NaN.
            self.is * (self.vs * b)
        }
    }
    fn traits(&self) -> &EdgeTraits {
        &self.traits
    }
    /// is·vs·(x + ln(1 + e^{−2x}) − ln 2), x = |v|/vs.
    fn cocontent_iv(&self, v: f64) -> Option<Iv> {
        if self.is < 0.0 {
            return None;
        }
        if v == 0.0 {
            return Some(Iv::pt(0.0));
        }
        let x = Iv::pt(v.abs()).div(Iv::pt(self.vs));
        let l = if x.hi < 0.1 {
            // ln cosh x = x²/2 − x⁴/12 + x⁶/45 − 17x⁸/2520 + …: alternating
            // with decreasing terms for x < 0.1, so the remainder after x⁶
            // is below 17x⁸/2520 < x⁸/100.
            let x2 = x.sqr();
            let s = x2
                .scale(0.5)
                .sub(x2.sqr().div(Iv::pt(12.0)))
                .add(x2.powi(3).div(Iv::pt(45.0)));
            let r = x2.powi(4).hi / 100.0;
            Iv::new((s.lo - r).next_down(), (s.hi + r).next_up())
        } else {
            x.add(x.scale(-2.0).exp().ln_1p())
                .sub(constant(std::f64::consts::LN_2))
        };
        Some(l.nonneg().scale(self.is).scale(self.vs))
    }
    /// F(μ) = is·vs·½[(1+t)ln(1+t) + (1−t)ln(1−t)], t = |μ|/is: finite up to
    /// the saturation (is·vs·ln 2 at |μ| = is) and +∞ beyond it.
    fn content_iv(&self, mu: f64) -> Option<Iv> {
        if self.is < 0.0 {
            return None;
        }
        let m = mu.abs();
        if m > self.is || (self.is == 0.0 && m > 0.0) {
            return Some(Iv::pt(f64::INFINITY));
        }
        if m == 0.0 {
            return Some(Iv::pt(0.0));
        }
        let k = Iv::pt(self.is).mul(Iv::pt(self.vs));
        if m == self.is {
            return Some(k.mul(constant(std::f64::consts::LN_2)));
        }
        // h(t) is increasing on [0, 1]: evaluate at the ends of t's enclosure.
        let t = Iv::pt(m).div(Iv::pt(self.is));
        let h = |t: f64| -> Iv {
            if t >= 1.0 {
                return constant(std::f64::consts::LN_2);
            }
            let t = Iv::pt(t);
            let one = Iv::pt(1.0);
            one.add(t)
                .mul(t.ln_1p())
                .add(one.sub(t).mul(t.neg().ln_1p()))
                .scale(0.5)
        };
        let r = h(t.lo).hull(h(t.hi.min(1.0)));
        Some(k.mul(r).nonneg())
    }
    /// For v, μ of one sign, |μ| < is: with t = μ/is and δ = v/vs − atanh t,
    /// the gap is is·vs·(ln(1 + 2 sinh²(δ/2) + t·sinh δ) − t·δ), whose
    /// rounding error is of order ε·|μ·(v − ψ⁻¹(μ))| rather than ε·|v·μ|.
    fn fenchel_gap(&self, v: f64, mu: f64) -> Option<Iv> {
        if self.is <= 0.0 || v == 0.0 || mu == 0.0 || (v > 0.0) != (mu > 0.0) {
            return power::default_gap(self, v, mu);
        }
        let (v, mu) = (v.abs(), mu.abs());
        let k = Iv::pt(self.is).mul(Iv::pt(self.vs));
        let a = Iv::pt(v).div(Iv::pt(self.vs));
        if mu > self.is {
            return Some(Iv::pt(f64::INFINITY));
        }
        if mu == self.is {
            return Some(k.mul(a.scale(-2.0).exp().ln_1p()).nonneg());
        }
        let t = Iv::pt(mu).div(Iv::pt(self.is));
        let t = Iv::new(t.lo, t.hi.min(1.0));
        let delta = a.sub(t.atanh());
        if !delta.is_finite() {
            return power::default_gap(self, v, mu);
        }
        // f(δ) = ln(cosh δ + t·sinh δ) − t·δ is convex with its minimum 0
        // at δ = 0, so over δ's enclosure it is largest at an end; each end
        // is a point, evaluated without the dependency of δ on itself.
        let f = |d: f64| -> Iv {
            let dd = Iv::pt(d);
            if d.abs() <= 1e-2 {
                // Taylor: f = (1−t²)(δ²/2 − t·δ³/3) + R, |R| ≤ δ⁴/12 since
                // f'''' = tanh''' and |tanh'''| ≤ 2.
                let one_t2 = Iv::pt(1.0).sub(t.sqr());
                let p = dd
                    .sqr()
                    .scale(0.5)
                    .sub(t.mul(dd.powi(3)).div(Iv::pt(3.0)))
                    .mul(one_t2);
                let r = (d.powi(4) / 12.0).next_up().next_up();
                Iv::new((p.lo - r).next_down(), (p.hi + r).next_up())
            } else {
                let sh = dd.scale(0.5).sinh();
                let x = sh.sqr().scale(2.0).add(t.mul(dd.sinh()));
                x.ln_1p().sub(t.mul(dd))
            }
        };
        let (a, b) = (f(delta.lo), f(delta.hi));
        let lo = if delta.lo <= 0.0 && delta.hi >= 0.0 {
            0.0
        } else {
            a.lo.min(b.lo)
        };
        let r = Iv::new(lo, a.hi.max(b.hi));
        Some(k.mul(r).nonneg())
    }
    fn ngspice(&self, v: &str) -> String {
        format!("{}*tanh({v}/{})", pnum(self.is), pnum(self.vs))
    }
    fn describe(&self) -> String {
        describe_params("tanh", &self.params())
    }
    fn params(&self) -> Vec<(&'static str, f64)> {
        vec![("is", self.is), ("vs", self.vs)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn contract() {
        contract::check(
            &Tanh::new(2.0, 0.5).unwrap(),
            &[-50.0, -1.0, 0.0, 0.3, 2.0, 400.0],
        );
    }
    #[test]
    fn content() {
        let t = Tanh::new(2.0, 0.5).unwrap();
        contract::check_content(
            &t,
            &[-50.0, -1.0, 0.0, 0.3, 2.0, 30.0],
            &[-2.0, -1.5, 0.0, 1e-3, 1.99, 2.0, 2.5],
        );
        // Beyond the saturation current the content is +∞; at it, is·vs·ln 2.
        assert_eq!(t.content(2.0 + 1e-12), Some(f64::INFINITY));
        assert!((t.content(-2.0).unwrap() - std::f64::consts::LN_2).abs() < 1e-15);
    }
}
