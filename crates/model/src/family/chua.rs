//! Ideal Chua diode: the three-segment piecewise-linear characteristic
//! through the origin, ψ(v) = gb·v + ½(ga − gb)(|v + bp| − |v − bp|): slope
//! `ga` inside |v| < bp, `gb` outside. Globally active (strictly negative)
//! when both slopes are negative.

use super::*;

#[derive(Debug, Clone)]
pub struct Chua {
    pub ga: f64,
    pub gb: f64,
    pub bp: f64,
    traits: EdgeTraits,
}

impl Chua {
    pub fn new(ga: f64, gb: f64, bp: f64) -> Result<Chua, String> {
        if !(bp > 0.0 && bp.is_finite()) {
            return Err(format!(
                "the breakpoint bp must be positive (got {})",
                super::num(bp)
            ));
        }
        // ψ on v > 0: ga·v up to bp, then gb·v + (ga−gb)·bp.
        // Zeros besides 0 on v > bp: v* = bp·(1 − ga/gb) when it exceeds bp.
        let mut zeros = vec![0.0];
        if gb != 0.0 {
            let vz = bp * (1.0 - ga / gb);
            if vz > bp {
                zeros.push(vz);
                zeros.insert(0, -vz);
            }
        }
        // ψ on (0, bp] has the sign of ga; on (bp, ∞) it runs from ga·bp with
        // slope gb, so it changes sign there iff ga and gb have opposite signs.
        let ps: i8 = if ga == 0.0 {
            gb.signum() as i8 * i8::from(gb != 0.0)
        } else if gb == 0.0 || gb.signum() == ga.signum() {
            ga.signum() as i8
        } else {
            2
        };
        let ns = if ps == 2 { 2 } else { -ps };
        let sign = if ga == 0.0 && gb == 0.0 {
            Sign::Zero
        } else {
            sign_from(ps, ns, ga == 0.0)
        };
        let (lo, hi) = (ga.min(gb), ga.max(gb));
        let traits = EdgeTraits {
            monotone: ga >= 0.0 && gb >= 0.0,
            strictly_monotone: ga > 0.0 && gb > 0.0,
            odd: true,
            unbounded: ga >= 0.0 && gb > 0.0,
            sign,
            zeros: if zeros.len() == 1 && ga != 0.0 {
                ZeroSet::Origin
            } else if ga == 0.0 {
                ZeroSet::Interval { lo: -bp, hi: bp }
            } else {
                ZeroSet::Points { points: zeros }
            },
            sector: (lo, hi),
            kinks: vec![-bp, bp],
            singular_slope: vec![],
            exact: true,
        };
        Ok(Chua { ga, gb, bp, traits })
    }
}

pub static DEF: FamilyDef = FamilyDef {
    name: "chua",
    aliases: &["chuadiode"],
    params: &[
        ParamSpec {
            name: "ga",
            default: None,
            doc: "inner slope (|v| < bp)",
        },
        ParamSpec {
            name: "gb",
            default: None,
            doc: "outer slope (|v| > bp)",
        },
        ParamSpec {
            name: "bp",
            default: Some(1.0),
            doc: "breakpoint (> 0)",
        },
    ],
    doc: "ψ(v) = gb·v + ½(ga − gb)(|v + bp| − |v − bp|)",
    gains: &[0, 1],
    build: |p| Ok(Arc::new(Chua::new(p[0], p[1], p[2])?)),
};

impl EdgeFunction for Chua {
    fn family(&self) -> Family {
        Family::Chua
    }
    fn eval(&self, v: f64) -> f64 {
        self.eval_slope(v).0
    }
    fn eval_slope(&self, v: f64) -> (f64, f64) {
        if v.abs() <= self.bp {
            (self.ga * v, self.ga)
        } else {
            (
                self.gb * v + v.signum() * (self.ga - self.gb) * self.bp,
                self.gb,
            )
        }
    }
    fn cocontent(&self, v: f64) -> f64 {
        let a = v.abs();
        if a <= self.bp {
            0.5 * self.ga * v * v
        } else {
            0.5 * self.ga * self.bp * self.bp
                + 0.5 * self.gb * (a * a - self.bp * self.bp)
                + (self.ga - self.gb) * self.bp * (a - self.bp)
        }
    }
    fn traits(&self) -> &EdgeTraits {
        &self.traits
    }
    fn inverse(&self, i: f64) -> Option<f64> {
        if !(self.ga > 0.0 && self.gb > 0.0) {
            return None;
        }
        let ib = self.ga * self.bp;
        Some(if i.abs() <= ib {
            i / self.ga
        } else {
            i.signum() * (self.bp + (i.abs() - ib) / self.gb)
        })
    }
    fn ngspice(&self, v: &str) -> String {
        format!(
            "{}*{v}+{}*(abs({v}+{})-abs({v}-{}))",
            pnum(self.gb),
            pnum(0.5 * (self.ga - self.gb)),
            pnum(self.bp),
            pnum(self.bp)
        )
    }
    fn describe(&self) -> String {
        describe_params("chua", &self.params())
    }
    fn params(&self) -> Vec<(&'static str, f64)> {
        vec![("ga", self.ga), ("gb", self.gb), ("bp", self.bp)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn contract() {
        let pts = [-9.0, -2.0, -0.5, 0.0, 0.3, 1.7, 12.0];
        for (ga, gb) in [(-1.0, -0.5), (-0.8, 0.4), (2.0, 0.5), (0.5, -0.1)] {
            contract::check(&Chua::new(ga, gb, 1.0).unwrap(), &pts);
        }
        assert_eq!(
            Chua::new(-1.0, -0.5, 1.0).unwrap().traits().sign,
            Sign::StrictlyNegative
        );
        assert_eq!(
            Chua::new(-0.8, 0.4, 1.0).unwrap().traits().sign,
            Sign::Indefinite
        );
        assert_eq!(
            Chua::new(2.0, 0.5, 1.0).unwrap().traits().sign,
            Sign::StrictlyPositive
        );
    }
}
