//! Linear edge ψ(v) = w·v (a resistor of conductance w; w < 0 is a strictly
//! negative edge).

use super::*;

#[derive(Debug, Clone)]
pub struct Linear {
    pub w: f64,
    traits: EdgeTraits,
}

impl Linear {
    pub fn new(w: f64) -> Linear {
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
            sector: (w, w),
            kinks: vec![],
            singular_slope: vec![],
            exact: true,
        };
        Linear { w, traits }
    }
}

pub static DEF: FamilyDef = FamilyDef {
    name: "linear",
    aliases: &["lin"],
    params: &[ParamSpec {
        name: "w",
        default: Some(1.0),
        doc: "conductance (1/ohm); negative for a negative edge",
    }],
    doc: "ψ(v) = w·v",
    gains: &[0],
    build: |p| Ok(Arc::new(Linear::new(p[0]))),
};

impl EdgeFunction for Linear {
    fn family(&self) -> Family {
        Family::Linear
    }
    fn eval(&self, v: f64) -> f64 {
        self.w * v
    }
    fn eval_slope(&self, v: f64) -> (f64, f64) {
        (self.w * v, self.w)
    }
    fn cocontent(&self, v: f64) -> f64 {
        0.5 * self.w * v * v
    }
    fn traits(&self) -> &EdgeTraits {
        &self.traits
    }
    fn inverse(&self, i: f64) -> Option<f64> {
        (self.w != 0.0).then(|| i / self.w)
    }
    fn cocontent_iv(&self, v: f64) -> Option<Iv> {
        (self.w >= 0.0).then(|| Iv::pt(v).sqr().scale(self.w).scale(0.5))
    }
    /// F(μ) = μ²/(2w); for w = 0 (ψ ≡ 0) F is 0 at μ = 0 and +∞ elsewhere.
    fn content_iv(&self, mu: f64) -> Option<Iv> {
        if self.w > 0.0 {
            Some(Iv::pt(mu).sqr().div(Iv::pt(2.0 * self.w)))
        } else if self.w == 0.0 {
            Some(Iv::pt(if mu == 0.0 { 0.0 } else { f64::INFINITY }))
        } else {
            None
        }
    }
    /// (μ − w·v)²/(2w): no cancellation.
    fn fenchel_gap(&self, v: f64, mu: f64) -> Option<Iv> {
        if self.w > 0.0 {
            let d = Iv::pt(mu).sub(Iv::pt(v).scale(self.w));
            Some(d.sqr().div(Iv::pt(2.0 * self.w)).nonneg())
        } else {
            self.content_iv(mu)
        }
    }
    fn ngspice(&self, v: &str) -> String {
        format!("{}*{v}", pnum(self.w))
    }
    fn describe(&self) -> String {
        describe_params("linear", &self.params())
    }
    fn params(&self) -> Vec<(&'static str, f64)> {
        vec![("w", self.w)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn contract() {
        for w in [2.0, -0.5, 0.0] {
            contract::check(&Linear::new(w), &[-3.0, -0.1, 0.0, 0.2, 5.0]);
        }
        assert_eq!(Linear::new(-1.0).traits().sign, Sign::StrictlyNegative);
    }
    #[test]
    fn content() {
        let l = Linear::new(2.0);
        contract::check_content(&l, &[-3.0, -0.1, 0.0, 0.2, 5.0], &[-4.0, 0.0, 1e-3, 7.0]);
        assert!(Linear::new(-1.0).content(1.0).is_none());
        assert_eq!(Linear::new(0.0).content(1.0), Some(f64::INFINITY));
        assert_eq!(Linear::new(0.0).content(0.0), Some(0.0));
    }
}
