//! Dead-zone edge ψ(v) = w·sgn(v)·max(|v| − d, 0): the paper's memristor-like
//! (positive but not strictly positive) edge; its equilibria are [−d, d].

use super::*;

#[derive(Debug, Clone)]
pub struct DeadZone {
    pub w: f64,
    pub d: f64,
    traits: EdgeTraits,
}

impl DeadZone {
    pub fn new(w: f64, d: f64) -> Result<DeadZone, String> {
        if !(d >= 0.0) {
            return Err(format!(
                "the dead-zone half width d must be ≥ 0 (got {})",
                super::num(d)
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
            strictly_monotone: w > 0.0 && d == 0.0,
            odd: true,
            unbounded: w > 0.0,
            sign: sign_from(s, -s, d > 0.0),
            zeros: if w == 0.0 {
                ZeroSet::Everywhere
            } else if d == 0.0 {
                ZeroSet::Origin
            } else {
                ZeroSet::Interval { lo: -d, hi: d }
            },
            sector: if d == 0.0 {
                (w, w)
            } else if w >= 0.0 {
                (0.0, w)
            } else {
                (w, 0.0)
            },
            kinks: if d > 0.0 { vec![-d, d] } else { vec![] },
            singular_slope: vec![],
            exact: true,
        };
        Ok(DeadZone { w, d, traits })
    }
}

pub static DEF: FamilyDef = FamilyDef {
    name: "deadzone",
    aliases: &["dead", "dz", "memristor"],
    params: &[
        ParamSpec {
            name: "w",
            default: Some(1.0),
            doc: "slope outside the dead zone",
        },
        ParamSpec {
            name: "d",
            default: Some(1.0),
            doc: "half width of the dead zone (≥ 0)",
        },
    ],
    doc: "ψ(v) = w·sgn(v)·max(|v| − d, 0)",
    gains: &[0],
    build: |p| Ok(Arc::new(DeadZone::new(p[0], p[1])?)),
};

impl EdgeFunction for DeadZone {
    fn family(&self) -> Family {
        Family::DeadZone
    }
    fn eval(&self, v: f64) -> f64 {
        let e = v.abs() - self.d;
        if e > 0.0 {
            self.w * v.signum() * e
        } else {
            0.0
        }
    }
    fn eval_slope(&self, v: f64) -> (f64, f64) {
        let e = v.abs() - self.d;
        if e > 0.0 {
            (self.w * v.signum() * e, self.w)
        } else {
            (0.0, 0.0)
        }
    }
    fn cocontent(&self, v: f64) -> f64 {
        let e = (v.abs() - self.d).max(0.0);
        0.5 * self.w * e * e
    }
    fn traits(&self) -> &EdgeTraits {
        &self.traits
    }
    fn cocontent_iv(&self, v: f64) -> Option<Iv> {
        if self.w < 0.0 {
            return None;
        }
        let e = Iv::pt(v.abs()).sub(Iv::pt(self.d));
        if e.hi <= 0.0 || v.abs() <= self.d {
            return Some(Iv::pt(0.0));
        }
        Some(e.nonneg().sqr().scale(self.w).scale(0.5))
    }
    /// F(μ) = d·|μ| + μ²/(2w): the kink at μ = 0 is the dead zone (ψ⁻¹(0) is
    /// the whole interval [−d, d]). For w = 0, 0 at μ = 0 and +∞ elsewhere.
    fn content_iv(&self, mu: f64) -> Option<Iv> {
        if self.w < 0.0 {
            return None;
        }
        if self.w == 0.0 {
            return Some(Iv::pt(if mu == 0.0 { 0.0 } else { f64::INFINITY }));
        }
        let m = Iv::pt(mu.abs());
        Some(m.scale(self.d).add(m.sqr().div(Iv::pt(2.0 * self.w))))
    }
    /// Case by case (μ ≥ 0 by symmetry), each a sum of non-negative terms:
    /// v ≥ d: (w(v − d) − μ)²/(2w); −d ≤ v < d: μ(d − v) + μ²/(2w);
    /// v < −d: w(v + d)²/2 + μ(d − v) + μ²/(2w).
    fn fenchel_gap(&self, v: f64, mu: f64) -> Option<Iv> {
        if self.w <= 0.0 {
            return power::default_gap(self, v, mu);
        }
        let (v, mu) = if mu < 0.0 { (-v, -mu) } else { (v, mu) };
        if mu == 0.0 {
            return self.cocontent_iv(v);
        }
        let (w, d) = (Iv::pt(self.w), Iv::pt(self.d));
        let m = Iv::pt(mu);
        let vv = Iv::pt(v);
        let quad = m.sqr().div(w.scale(2.0));
        let r = if v >= self.d {
            vv.sub(d).mul(w).sub(m).sqr().div(w.scale(2.0))
        } else if v >= -self.d {
            m.mul(d.sub(vv)).add(quad)
        } else {
            vv.add(d)
                .sqr()
                .mul(w)
                .scale(0.5)
                .add(m.mul(d.sub(vv)))
                .add(quad)
        };
        Some(r.nonneg())
    }
    fn ngspice(&self, v: &str) -> String {
        format!("{}*sgn({v})*max(abs({v})-{},0)", pnum(self.w), pnum(self.d))
    }
    fn describe(&self) -> String {
        describe_params("deadzone", &self.params())
    }
    fn params(&self) -> Vec<(&'static str, f64)> {
        vec![("w", self.w), ("d", self.d)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn contract() {
        contract::check(
            &DeadZone::new(1.0, 1.0).unwrap(),
            &[-4.0, -1.5, -0.5, 0.0, 0.9, 1.2, 7.0],
        );
        contract::check(&DeadZone::new(2.0, 0.0).unwrap(), &[-1.0, 0.5]);
        let t = DeadZone::new(1.0, 1.0).unwrap();
        assert_eq!(t.traits().sign, Sign::Positive);
        assert_eq!(t.traits().zeros.around_origin(), Some((-1.0, 1.0)));
    }
    #[test]
    fn content() {
        let dz = DeadZone::new(1.5, 1.0).unwrap();
        contract::check_content(
            &dz,
            &[-4.0, -1.5, -1.0, -0.5, 0.0, 0.9, 1.0, 1.2, 7.0],
            &[-3.0, -1e-3, 0.0, 0.5, 2.0],
        );
        // The kink: F(μ) ≈ d·|μ| for small μ, so F'(0±) = ±d.
        assert!((dz.content(1e-9).unwrap() - (1e-9 + 1e-18 / 3.0)).abs() < 1e-24);
        contract::check_content(
            &DeadZone::new(2.0, 0.0).unwrap(),
            &[-1.0, 0.5],
            &[-1.0, 0.3],
        );
    }
}
