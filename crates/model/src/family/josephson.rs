//! Josephson-junction edge ψ(v) = ic·sin(v/φ): neither positive nor negative
//! (paper, Fig. 2c); equilibria at v = kπφ.

use super::*;

#[derive(Debug, Clone)]
pub struct Josephson {
    pub ic: f64,
    pub phi: f64,
    traits: EdgeTraits,
}

/// min over x ≠ 0 of sin(x)/x (attained at x ≈ 4.4934).
const SINC_MIN: f64 = -0.217_233_628_211_221_7;

impl Josephson {
    pub fn new(ic: f64, phi: f64) -> Result<Josephson, String> {
        if !(phi > 0.0 && phi.is_finite()) {
            return Err(format!("phi must be positive (got {})", super::num(phi)));
        }
        let g = ic / phi;
        let traits = EdgeTraits {
            monotone: ic == 0.0,
            strictly_monotone: false,
            odd: true,
            unbounded: false,
            sign: if ic == 0.0 {
                Sign::Zero
            } else {
                Sign::Indefinite
            },
            zeros: if ic == 0.0 {
                ZeroSet::Everywhere
            } else {
                ZeroSet::Periodic {
                    period: std::f64::consts::PI * phi,
                }
            },
            sector: if g >= 0.0 {
                (SINC_MIN * g, g)
            } else {
                (g, SINC_MIN * g)
            },
            kinks: vec![],
            singular_slope: vec![],
            exact: true,
        };
        Ok(Josephson { ic, phi, traits })
    }
}

pub static DEF: FamilyDef = FamilyDef {
    name: "josephson",
    aliases: &["jj", "sin"],
    params: &[
        ParamSpec {
            name: "ic",
            default: Some(1.0),
            doc: "critical current",
        },
        ParamSpec {
            name: "phi",
            default: Some(1.0),
            doc: "flux (tension) scale φ > 0",
        },
    ],
    doc: "ψ(v) = ic·sin(v/φ)",
    gains: &[0],
    build: |p| Ok(Arc::new(Josephson::new(p[0], p[1])?)),
};

impl EdgeFunction for Josephson {
    fn family(&self) -> Family {
        Family::Josephson
    }
    fn eval(&self, v: f64) -> f64 {
        self.ic * (v / self.phi).sin()
    }
    fn eval_slope(&self, v: f64) -> (f64, f64) {
        let (s, c) = (v / self.phi).sin_cos();
        (self.ic * s, self.ic * c / self.phi)
    }
    fn cocontent(&self, v: f64) -> f64 {
        // 1 − cos x = 2 sin²(x/2), accurate for small x.
        let h = (0.5 * v / self.phi).sin();
        let r = 2.0 * self.ic * self.phi * h * h;
        if r.is_finite() {
            r
        } else {
            // 2·ic·phi overflows (ic = 1e308): at v = 0 the value is 0, not
            // inf·0 = NaN.
            2.0 * h * h * self.phi * self.ic
        }
    }
    fn traits(&self) -> &EdgeTraits {
        &self.traits
    }
    fn ngspice(&self, v: &str) -> String {
        format!("{}*sin({v}/{})", pnum(self.ic), pnum(self.phi))
    }
    fn describe(&self) -> String {
        describe_params("josephson", &self.params())
    }
    fn params(&self) -> Vec<(&'static str, f64)> {
        vec![("ic", self.ic), ("phi", self.phi)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn contract() {
        contract::check(
            &Josephson::new(2.0, 0.5).unwrap(),
            &[-7.0, -1.0, 0.0, 0.3, 2.0, 40.0],
        );
    }
}
