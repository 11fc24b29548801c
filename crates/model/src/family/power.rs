//! Power-law edge ψ(v) = w·sgn(v)·|v|^α (the finite-time consensus protocol
//! of the paper's section V for 0 < α < 1). For α < 1 the slope is infinite
//! at v = 0; the inverse v = sgn(i)·|i/w|^{1/α} has a finite slope, which is
//! why solvers treat these edges in current-controlled form.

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
}
