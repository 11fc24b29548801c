//! Tunnel-diode edge: an N-shaped current through the origin,
//! ψ(v) = ip·(v/vp)·e^{1 − v/vp} + is·(e^{v/vt} − 1):
//! the tunnelling current peaks at (vp, ip), falls into a valley, and the
//! diode current takes over. Strictly positive (v·ψ(v) > 0 for v ≠ 0) but
//! not monotone (paper, Fig. 2a). Exponentials are continued linearly past
//! an argument of 50 (as SPICE device models limit them) so that the
//! function stays finite and C¹ everywhere.

use super::*;

const XMAX: f64 = 50.0;

/// exp limited to linear growth beyond XMAX: value and derivative.
fn lexp(x: f64) -> (f64, f64) {
    if x <= XMAX {
        let e = x.exp();
        (e, e)
    } else {
        let e = XMAX.exp();
        (e * (1.0 + x - XMAX), e)
    }
}

#[derive(Debug, Clone)]
pub struct Tunnel {
    pub ip: f64,
    pub vp: f64,
    pub is: f64,
    pub vt: f64,
    traits: EdgeTraits,
}

impl Tunnel {
    pub fn new(ip: f64, vp: f64, is: f64, vt: f64) -> Result<Tunnel, String> {
        for (n, x) in [("ip", ip), ("vp", vp), ("is", is), ("vt", vt)] {
            if !(x > 0.0 && x.is_finite()) {
                return Err(format!("{n} must be positive (got {})", super::num(x)));
            }
        }
        let mut t = Tunnel {
            ip,
            vp,
            is,
            vt,
            traits: EdgeTraits {
                monotone: false,
                strictly_monotone: false,
                odd: false,
                unbounded: true,
                sign: Sign::StrictlyPositive,
                zeros: ZeroSet::Origin,
                sector: (0.0, 0.0),
                kinks: vec![],
                singular_slope: vec![],
                exact: true,
            },
        };
        // Monotone iff the valley does not dip: check the slope on a fine grid
        // of the region where the tunnelling current decays (vp .. vp + 60·max(vp, vt)).
        let mut mono = true;
        let span = 60.0 * vp.max(vt);
        let n = 4000;
        for k in 0..=n {
            let v = vp * 0.5 + span * k as f64 / n as f64;
            if t.eval_slope(v).1 < 0.0 {
                mono = false;
                break;
            }
        }
        t.traits.monotone = mono;
        t.traits.strictly_monotone = mono;
        // Sector: ψ(v)/v → ip·e/vp + is/vt at 0; large for |v| large; the
        // infimum sits in the valley. Found on a grid (positive: ψ/v > 0).
        let mut lo = f64::INFINITY;
        let mut hi: f64 = 0.0;
        for k in 1..=n {
            for s in [-1.0, 1.0] {
                let v = s * span * (k as f64 / n as f64).powi(2);
                let r = t.eval(v) / v;
                lo = lo.min(r);
                hi = hi.max(r);
            }
        }
        t.traits.sector = (lo, hi);
        Ok(t)
    }

    fn tunnel_part(&self, v: f64) -> (f64, f64) {
        let (e, de) = lexp(1.0 - v / self.vp);
        let s = v / self.vp;
        (self.ip * s * e, self.ip / self.vp * (e - s * de))
    }

    fn diode_part(&self, v: f64) -> (f64, f64) {
        let (e, de) = lexp(v / self.vt);
        (self.is * (e - 1.0), self.is * de / self.vt)
    }
}

pub static DEF: FamilyDef = FamilyDef {
    name: "tunnel",
    aliases: &["tunneldiode", "esaki"],
    params: &[
        ParamSpec {
            name: "ip",
            default: Some(1e-3),
            doc: "peak current",
        },
        ParamSpec {
            name: "vp",
            default: Some(0.1),
            doc: "peak voltage",
        },
        ParamSpec {
            name: "is",
            default: Some(1e-12),
            doc: "diode saturation current",
        },
        ParamSpec {
            name: "vt",
            default: Some(0.026),
            doc: "diode thermal voltage",
        },
    ],
    doc: "ψ(v) = ip·(v/vp)·e^{1−v/vp} + is·(e^{v/vt} − 1)",
    gains: &[0, 2],
    build: |p| Ok(Arc::new(Tunnel::new(p[0], p[1], p[2], p[3])?)),
};

impl EdgeFunction for Tunnel {
    fn family(&self) -> Family {
        Family::Tunnel
    }
    fn eval(&self, v: f64) -> f64 {
        self.eval_slope(v).0
    }
    fn eval_slope(&self, v: f64) -> (f64, f64) {
        let (a, da) = self.tunnel_part(v);
        let (b, db) = self.diode_part(v);
        (a + b, da + db)
    }
    fn cocontent(&self, v: f64) -> f64 {
        // Tunnelling part: ip·vp·∫₀^{v/vp} s·lexp(1−s) ds.
        let sig = v / self.vp;
        let s0 = 1.0 - XMAX;
        let f = |s: f64| -(s + 1.0) * (1.0 - s).exp();
        let t = if sig >= s0 {
            f(sig) - f(0.0)
        } else {
            let ex = XMAX.exp();
            (f(s0) - f(0.0))
                + ex * ((2.0 - XMAX) * 0.5 * (sig * sig - s0 * s0)
                    - (sig.powi(3) - s0.powi(3)) / 3.0)
        };
        let tunnel = self.ip * self.vp * t;
        // Diode part.
        let x = v / self.vt;
        let diode = if x <= XMAX {
            self.is * (self.vt * x.exp_m1() - v)
        } else {
            let vx = XMAX * self.vt;
            let ex = XMAX.exp();
            self.is * (self.vt * XMAX.exp_m1() - vx)
                + self.is
                    * (ex * ((1.0 - XMAX) * (v - vx) + (v * v - vx * vx) / (2.0 * self.vt))
                        - (v - vx))
        };
        tunnel + diode
    }
    fn traits(&self) -> &EdgeTraits {
        &self.traits
    }
    fn ngspice(&self, v: &str) -> String {
        let lim = |arg: String| {
            format!(
                "(({arg})<{x} ? exp({arg}) : exp({x})*(1+({arg})-{x}))",
                x = num(XMAX)
            )
        };
        format!(
            "{ip}*({v}/{vp})*{e1}+{is}*({e2}-1)",
            ip = pnum(self.ip),
            vp = pnum(self.vp),
            is = pnum(self.is),
            e1 = lim(format!("1-{v}/{}", pnum(self.vp))),
            e2 = lim(format!("{v}/{}", pnum(self.vt)))
        )
    }
    fn describe(&self) -> String {
        describe_params("tunnel", &self.params())
    }
    fn params(&self) -> Vec<(&'static str, f64)> {
        vec![
            ("ip", self.ip),
            ("vp", self.vp),
            ("is", self.is),
            ("vt", self.vt),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn contract() {
        let t = Tunnel::new(1e-3, 0.1, 1e-12, 0.026).unwrap();
        contract::check(&t, &[-3.0, -0.2, 0.0, 0.05, 0.1, 0.3, 0.5, 0.8]);
        assert!(!t.traits().monotone);
        // N shape: peak at vp, valley lower, then rising.
        assert!((t.eval(0.1) - 1e-3).abs() < 1e-6);
        assert!(t.eval(0.35) < 0.5e-3);
        assert!(t.eval(0.7) > 1e-3);
        // Limited exponentials stay finite far out.
        assert!(t.eval(100.0).is_finite() && t.eval(-100.0).is_finite());
        assert!(t.cocontent(100.0).is_finite() && t.cocontent(-100.0).is_finite());
    }
}
