//! Piecewise-linear table edge: linear interpolation between (v, i) points,
//! linear extrapolation with the end segments (as ngspice's `pwl`). Given
//! inline in a `.model NAME pwl (v,i) ...` card or read from a CSV file, so
//! that an equivalent edge function computed by `dc sweep --emit-model` can
//! be reused as an edge.

use super::*;
use crate::expr::pwl_eval;

#[derive(Debug, Clone)]
pub struct Pwl {
    pub points: Vec<(f64, f64)>,
    /// ∫_{x_0}^{x_k} ψ for each breakpoint k.
    cum: Vec<f64>,
    traits: EdgeTraits,
}

impl Pwl {
    pub fn new(points: Vec<(f64, f64)>) -> Result<Pwl, String> {
        if points.len() < 2 {
            return Err(format!(
                "a pwl table needs at least two points (got {})",
                points.len()
            ));
        }
        for (k, w) in points.windows(2).enumerate() {
            if !(w[1].0 > w[0].0) {
                return Err(format!(
                    "tensions must increase strictly: point {} ({}) is not above point {} ({})",
                    k + 2,
                    super::num(w[1].0),
                    k + 1,
                    super::num(w[0].0)
                ));
            }
        }
        if points.iter().any(|p| !p.0.is_finite() || !p.1.is_finite()) {
            return Err("a pwl table contains a value that is not finite".into());
        }
        let mut cum = vec![0.0];
        for w in points.windows(2) {
            let last = *cum.last().unwrap();
            cum.push(last + 0.5 * (w[0].1 + w[1].1) * (w[1].0 - w[0].0));
        }
        let mut p = Pwl {
            points,
            cum,
            traits: EdgeTraits {
                monotone: true,
                strictly_monotone: true,
                odd: true,
                unbounded: true,
                sign: Sign::Zero,
                zeros: ZeroSet::Origin,
                sector: (0.0, 0.0),
                kinks: vec![],
                singular_slope: vec![],
                exact: true,
            },
        };
        p.traits = p.compute_traits();
        Ok(p)
    }

    /// ∫_{x_0}^{x} ψ.
    fn prim(&self, x: f64) -> f64 {
        let pts = &self.points;
        let n = pts.len();
        let k = match pts
            .binary_search_by(|p| p.0.partial_cmp(&x).unwrap_or(std::cmp::Ordering::Less))
        {
            Ok(i) => i.min(n - 2),
            Err(i) => i.clamp(1, n - 1) - 1,
        };
        let (x0, y0) = pts[k];
        let (y, _) = pwl_eval(pts, x);
        self.cum[k] + 0.5 * (y0 + y) * (x - x0)
    }

    fn compute_traits(&self) -> EdgeTraits {
        let pts = &self.points;
        let n = pts.len();
        let slopes: Vec<f64> = pts
            .windows(2)
            .map(|w| (w[1].1 - w[0].1) / (w[1].0 - w[0].0))
            .collect();
        let monotone = slopes.iter().all(|s| *s >= 0.0);
        let strictly = slopes.iter().all(|s| *s > 0.0);
        let unbounded = slopes[0] > 0.0 && slopes[n - 2] > 0.0;
        // The function is linear between the nodes x_k (plus 0) and on the two
        // rays; its sign on each side is decided by the values at those nodes
        // and the end slopes.
        let mut xs: Vec<f64> = pts.iter().map(|p| p.0).collect();
        xs.push(0.0);
        xs.sort_by(f64::total_cmp);
        xs.dedup();
        let lo = xs[0];
        let hi = *xs.last().unwrap();
        let tail_r = slopes[n - 2];
        let tail_l = slopes[0];
        let f = |v: f64| pwl_eval(pts, v).0;
        let eps = 1e-300;
        let side = |pos: bool| -> (i8, bool) {
            // sample the nodes strictly on this side, plus a far point
            let mut vals: Vec<f64> = xs
                .iter()
                .filter(|x| if pos { **x > 0.0 } else { **x < 0.0 })
                .map(|x| f(*x))
                .collect();
            let far = if pos {
                hi.max(0.0) + 1.0
            } else {
                lo.min(0.0) - 1.0
            };
            vals.push(f(far));
            let tail = if pos { tail_r } else { -tail_l };
            let mut s = 0i8;
            let mut zero = false;
            let mut all: Vec<i8> = vals
                .iter()
                .map(|y| {
                    if *y > eps {
                        1
                    } else if *y < -eps {
                        -1
                    } else {
                        0
                    }
                })
                .collect();
            all.push(if tail > 0.0 {
                1
            } else if tail < 0.0 {
                -1
            } else {
                all.last().copied().unwrap_or(0)
            });
            for a in all {
                if a == 0 {
                    zero = true;
                    continue;
                }
                if s == 0 {
                    s = a;
                } else if s != a {
                    return (2, zero);
                }
            }
            (s, zero)
        };
        let (ps, pz) = side(true);
        let (ns, nz) = side(false);
        let zero_elsewhere = pz && ps != 0 || nz && ns != 0;
        let sign = if f(0.0).abs() > eps {
            Sign::Indefinite
        } else {
            sign_from(ps, ns, zero_elsewhere)
        };
        // Zero set: collect intervals where ψ = 0.
        let mut zeros: Vec<(f64, f64)> = Vec::new();
        let mut push = |a: f64, b: f64| {
            if let Some(l) = zeros.last_mut() {
                if l.1 >= a {
                    l.1 = l.1.max(b);
                    return;
                }
            }
            zeros.push((a, b));
        };
        // left ray
        let (x0, y0) = pts[0];
        if tail_l == 0.0 && y0 == 0.0 {
            push(f64::NEG_INFINITY, x0);
        } else if tail_l != 0.0 {
            let z = x0 - y0 / tail_l;
            if z < x0 {
                push(z, z);
            }
        }
        for w in pts.windows(2) {
            let (a, ya) = w[0];
            let (b, yb) = w[1];
            if ya == 0.0 && yb == 0.0 {
                push(a, b);
            } else if ya == 0.0 {
                push(a, a);
            } else if ya * yb < 0.0 {
                let z = a - ya * (b - a) / (yb - ya);
                push(z, z);
            }
        }
        let (xn, yn) = pts[n - 1];
        if yn == 0.0 {
            push(xn, if tail_r == 0.0 { f64::INFINITY } else { xn });
        } else if tail_r != 0.0 {
            let z = xn - yn / tail_r;
            if z > xn {
                push(z, z);
            }
        }
        let zs = if zeros.len() == 1 && zeros[0] == (0.0, 0.0) {
            ZeroSet::Origin
        } else if zeros.len() == 1 && zeros[0].0 <= 0.0 && zeros[0].1 >= 0.0 {
            ZeroSet::Interval {
                lo: zeros[0].0,
                hi: zeros[0].1,
            }
        } else if zeros.iter().all(|(a, b)| a == b) {
            ZeroSet::Points {
                points: zeros.iter().map(|z| z.0).collect(),
            }
        } else {
            ZeroSet::Sampled { intervals: zeros }
        };
        let odd = pts
            .iter()
            .all(|p| (f(-p.0) + p.1).abs() <= 1e-12 * (1.0 + p.1.abs()))
            && f(0.0).abs() <= 1e-12;
        // Sector: ψ(v)/v is monotone between nodes (hyperbola), so extremes
        // occur at nodes or at the limits 0± and ±∞.
        let mut s_lo = f64::INFINITY;
        let mut s_hi = f64::NEG_INFINITY;
        let mut probe = |v: f64| {
            if v != 0.0 {
                let r = f(v) / v;
                s_lo = s_lo.min(r);
                s_hi = s_hi.max(r);
            }
        };
        for x in &xs {
            probe(*x);
        }
        probe(1e-12);
        probe(-1e-12);
        probe(1e300);
        probe(-1e300);
        EdgeTraits {
            monotone,
            strictly_monotone: strictly,
            odd,
            unbounded,
            sign,
            zeros: zs,
            sector: (s_lo, s_hi),
            kinks: pts[1..n - 1].iter().map(|p| p.0).collect(),
            singular_slope: vec![],
            exact: true,
        }
    }
}

/// Enclosures for certificates: the edge is the exact linear interpolant of
/// the table's floats (and its end segments extended).
impl Pwl {
    fn slope_iv(&self, i: usize) -> Iv {
        let (a, b) = (self.points[i], self.points[i + 1]);
        Iv::pt(b.1)
            .sub(Iv::pt(a.1))
            .div(Iv::pt(b.0).sub(Iv::pt(a.0)))
    }
    /// ψ(t) enclosed: a breakpoint's own value, else the interpolant.
    fn psi_iv(&self, t: f64) -> Iv {
        let pts = &self.points;
        let n = pts.len();
        if let Some(p) = pts.iter().find(|p| p.0 == t) {
            return Iv::pt(p.1);
        }
        let k = pts.iter().rposition(|p| p.0 < t).unwrap_or(0).min(n - 2);
        let (xk, yk) = pts[k];
        Iv::pt(yk).add(self.slope_iv(k).mul(Iv::pt(t).sub(Iv::pt(xk))))
    }
    /// G(x) = ∫₀^x ψ enclosed, as trapezoids between 0, the breakpoints
    /// strictly between 0 and x, and x (exact for the interpolant).
    fn g_iv(&self, x: f64) -> Iv {
        if x == 0.0 {
            return Iv::pt(0.0);
        }
        let (a, b) = if x > 0.0 { (0.0, x) } else { (x, 0.0) };
        let mut ts = vec![a];
        ts.extend(self.points.iter().map(|p| p.0).filter(|&t| t > a && t < b));
        ts.push(b);
        let mut acc = Iv::pt(0.0);
        for w in ts.windows(2) {
            acc = acc.add(
                self.psi_iv(w[0])
                    .add(self.psi_iv(w[1]))
                    .mul(Iv::pt(w[1]).sub(Iv::pt(w[0])))
                    .scale(0.5),
            );
        }
        if x > 0.0 {
            acc
        } else {
            acc.neg()
        }
    }
}

impl EdgeFunction for Pwl {
    fn family(&self) -> Family {
        Family::Pwl
    }
    fn eval(&self, v: f64) -> f64 {
        pwl_eval(&self.points, v).0
    }
    fn eval_slope(&self, v: f64) -> (f64, f64) {
        pwl_eval(&self.points, v)
    }
    fn cocontent(&self, v: f64) -> f64 {
        self.prim(v) - self.prim(0.0)
    }
    fn traits(&self) -> &EdgeTraits {
        &self.traits
    }
    fn inverse(&self, i: f64) -> Option<f64> {
        if self.traits.strictly_monotone && self.traits.unbounded {
            invert_monotone(self, i)
        } else {
            None
        }
    }
    fn cocontent_iv(&self, v: f64) -> Option<Iv> {
        self.traits.monotone.then(|| self.g_iv(v))
    }
    /// F(μ) = μ·x_i − G(x_i) + (μ − y_i)²/(2 s_i) on the segment i whose
    /// current range holds μ (slope s_i > 0); μ·x_i − G(x_i) when μ is a
    /// table value y_i; +∞ beyond a flat end segment.
    fn content_iv(&self, mu: f64) -> Option<Iv> {
        if !self.traits.monotone {
            return None;
        }
        let pts = &self.points;
        let n = pts.len();
        let at = |i: usize, s: Option<Iv>| -> Iv {
            let (x, y) = pts[i];
            let base = Iv::pt(mu).mul(Iv::pt(x)).sub(self.g_iv(x));
            match s {
                Some(s) => base.add(Iv::pt(mu).sub(Iv::pt(y)).sqr().div(s.scale(2.0))),
                None => base,
            }
        };
        if let Some(i) = pts.iter().position(|p| p.1 == mu) {
            return Some(at(i, None));
        }
        if mu < pts[0].1 {
            return Some(if pts[1].1 == pts[0].1 {
                Iv::pt(f64::INFINITY)
            } else {
                at(0, Some(self.slope_iv(0)))
            });
        }
        if mu > pts[n - 1].1 {
            return Some(if pts[n - 1].1 == pts[n - 2].1 {
                Iv::pt(f64::INFINITY)
            } else {
                at(n - 1, Some(self.slope_iv(n - 2)))
            });
        }
        let i = (0..n - 1).find(|&i| pts[i].1 < mu && mu < pts[i + 1].1)?;
        Some(at(i, Some(self.slope_iv(i))))
    }
    fn ngspice(&self, v: &str) -> String {
        let mut s = format!("pwl({v}");
        for (a, b) in &self.points {
            s.push_str(&format!(",{},{}", num(*a), num(*b)));
        }
        s.push(')');
        s
    }
    fn describe(&self) -> String {
        let (a, b) = (self.points[0], self.points[self.points.len() - 1]);
        format!(
            "pwl({} points on [{}, {}])",
            self.points.len(),
            num(a.0),
            num(b.0)
        )
    }
    fn params(&self) -> Vec<(&'static str, f64)> {
        vec![("points", self.points.len() as f64)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn contract() {
        let p = Pwl::new(vec![
            (-2.0, -3.0),
            (-1.0, -1.0),
            (0.0, 0.0),
            (1.0, 1.0),
            (2.0, 3.0),
        ])
        .unwrap();
        contract::check(&p, &[-5.0, -1.5, -0.3, 0.0, 0.4, 1.5, 9.0]);
        assert!(p.traits().odd && p.traits().monotone);
        assert_eq!(p.traits().sign, Sign::StrictlyPositive);
        let dz = Pwl::new(vec![(-2.0, -1.0), (-1.0, 0.0), (1.0, 0.0), (2.0, 1.0)]).unwrap();
        assert_eq!(dz.traits().sign, Sign::Positive);
        assert_eq!(dz.traits().zeros, ZeroSet::Interval { lo: -1.0, hi: 1.0 });
        contract::check(&dz, &[-3.0, -1.5, 0.0, 0.5, 1.5, 3.0]);
        let neg = Pwl::new(vec![(-1.0, 2.0), (1.0, -2.0)]).unwrap();
        assert_eq!(neg.traits().sign, Sign::StrictlyNegative);
        assert!(Pwl::new(vec![(0.0, 0.0), (0.0, 1.0)]).is_err());
    }
    #[test]
    fn content() {
        let p = Pwl::new(vec![
            (-2.0, -3.0),
            (-1.0, -1.0),
            (0.5, 0.25),
            (1.0, 1.0),
            (2.0, 3.0),
        ])
        .unwrap();
        contract::check_content(
            &p,
            &[-5.0, -1.5, -0.3, 0.0, 0.4, 1.5, 9.0],
            &[-7.0, -1.0, -0.5, 0.0, 0.1, 2.0, 11.0],
        );
        // A dead zone as a table (flat middle) and a saturating one (flat ends).
        let dz = Pwl::new(vec![(-2.0, -1.0), (-1.0, 0.0), (1.0, 0.0), (2.0, 1.0)]).unwrap();
        contract::check_content(
            &dz,
            &[-3.0, -1.5, 0.0, 0.5, 1.5, 3.0],
            &[-2.0, -0.5, 0.0, 0.5, 2.0],
        );
        let sat = Pwl::new(vec![(-3.0, -1.0), (-1.0, -1.0), (1.0, 1.0), (3.0, 1.0)]).unwrap();
        assert_eq!(sat.content(1.5), Some(f64::INFINITY));
        assert!((sat.content(1.0).unwrap() - 0.5).abs() < 1e-15);
        let neg = Pwl::new(vec![(-1.0, 2.0), (1.0, -2.0)]).unwrap();
        assert!(neg.content(0.0).is_none());
    }
}
