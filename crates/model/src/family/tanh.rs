//! Saturating edge ψ(v) = is·tanh(v/vs): strictly positive and monotone but
//! bounded (so not input strictly passive, and not onto).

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
}
