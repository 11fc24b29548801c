//! `.meas tran` measurements, evaluated on a transient's samples and
//! printed as ngspice prints them.
//!
//! The samples are the transient's accepted time points (as ngspice
//! evaluates `.meas` on its accepted points, not on the `.tran` output
//! grid: with a coarse grid a crossing or a peak would be off by up to a
//! grid interval); between them a signal is taken as linear (crossing times and `find … at=` are interpolated, `avg`,
//! `rms` and `integ` use the trapezoidal rule, with the window's ends
//! interpolated). Crossings are counted as ngspice does: a rise is a sample
//! below the value followed by one at or above it, a fall the reverse.

pub use sncircuit_netlist::ast::{Crossing, MeasStat};

/// What a `.meas` card (or a `.save`/`.print` column) reads: a node
/// voltage `V(pos)` or `V(pos, neg)` (`None` is ground), or, when `current`
/// is set, the branch current `I(vname)` of voltage source `current`
/// (index in `Circuit::vsources`; `pos` and `neg` are then `None`), in
/// SPICE's sign: positive into the + terminal, through the source, out of
/// the − terminal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Probe {
    pub pos: Option<usize>,
    pub neg: Option<usize>,
    pub current: Option<usize>,
}

impl Probe {
    /// The voltage of node `k` to ground.
    pub fn node(k: usize) -> Probe {
        Probe {
            pos: Some(k),
            neg: None,
            current: None,
        }
    }

    /// The current through voltage source `s`.
    pub fn source_current(s: usize) -> Probe {
        Probe {
            pos: None,
            neg: None,
            current: Some(s),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Cond {
    pub probe: Probe,
    pub val: f64,
    pub crossing: Crossing,
    /// Crossings before this time are not counted.
    pub td: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Kind {
    FindAt {
        probe: Probe,
        at: f64,
    },
    When(Cond),
    Stat {
        stat: MeasStat,
        probe: Probe,
        from: Option<f64>,
        to: Option<f64>,
    },
    TrigTarg {
        trig: Cond,
        targ: Cond,
    },
}

#[derive(Debug, Clone, PartialEq)]
pub struct Measure {
    pub name: String,
    pub kind: Kind,
}

/// A measured value and the extra fields ngspice prints after it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Measured {
    pub name: String,
    pub value: f64,
    pub extra: Vec<(&'static str, f64)>,
    /// ngspice prints `when`, `rms` and `integ` with five decimals and a
    /// sign column, the other forms with six.
    #[serde(skip)]
    pub short: bool,
}

impl Measured {
    /// ngspice's line: `name                =  1.234560e-03 at=  2.000000e-03`.
    pub fn line(&self) -> String {
        let f = |x: f64| {
            if self.short {
                let e = c_exp_digits(x, 5);
                if x >= 0.0 {
                    format!(" {e}")
                } else {
                    e
                }
            } else {
                c_exp(x)
            }
        };
        let mut s = format!("{:<20}=  {}", self.name, f(self.value));
        for (k, v) in &self.extra {
            let v = if self.short {
                c_exp_digits(*v, 5)
            } else {
                c_exp(*v)
            };
            s.push_str(&format!(" {k}=  {v}"));
        }
        s
    }
}

/// C's `%e`: six decimals and an exponent of at least two digits.
pub fn c_exp(x: f64) -> String {
    c_exp_digits(x, 6)
}

fn c_exp_digits(x: f64, digits: usize) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    let s = format!("{x:.digits$e}");
    let (m, e) = s.split_once('e').expect("exponent");
    let (sign, digits) = match e.strip_prefix('-') {
        Some(d) => ('-', d),
        None => ('+', e),
    };
    format!("{m}e{sign}{digits:0>2}")
}

impl Measure {
    /// Evaluates on samples `times` (increasing) with `signal(probe)` the
    /// probe's value at each sample. `Err` says why the measurement failed
    /// (ngspice then prints `failed`).
    pub fn evaluate(
        &self,
        times: &[f64],
        signal: &dyn Fn(&Probe) -> Vec<f64>,
    ) -> Result<Measured, String> {
        if times.len() < 2 {
            return Err("fewer than two output points".into());
        }
        let (t0, t1) = (times[0], times[times.len() - 1]);
        let short = matches!(
            self.kind,
            Kind::When(_)
                | Kind::Stat {
                    stat: MeasStat::Rms | MeasStat::Integ,
                    ..
                }
        );
        let out = |value: f64, extra: Vec<(&'static str, f64)>| Measured {
            name: self.name.clone(),
            value,
            extra,
            short,
        };
        match &self.kind {
            Kind::FindAt { probe, at } => {
                if !(*at >= t0 && *at <= t1) {
                    return Err(format!("at={at} is outside the run ({t0} to {t1})"));
                }
                Ok(out(interp(times, &signal(probe), *at), vec![]))
            }
            Kind::When(c) => Ok(out(crossing(times, &signal(&c.probe), c)?, vec![])),
            Kind::TrigTarg { trig, targ } => {
                let a = crossing(times, &signal(&trig.probe), trig)?;
                let b = crossing(times, &signal(&targ.probe), targ)?;
                Ok(out(b - a, vec![("targ", b), ("trig", a)]))
            }
            Kind::Stat {
                stat,
                probe,
                from,
                to,
            } => {
                let from = from.unwrap_or(t0);
                let to = to.unwrap_or(t1);
                if !(from >= t0 && to <= t1 && from < to) {
                    return Err(format!(
                        "the window from={from} to={to} is not inside the run ({t0} to {t1})"
                    ));
                }
                let s = signal(probe);
                // The window's samples, its ends interpolated.
                let mut pts = vec![(from, interp(times, &s, from))];
                for (t, v) in times.iter().zip(&s) {
                    if *t > from && *t < to {
                        pts.push((*t, *v));
                    }
                }
                pts.push((to, interp(times, &s, to)));
                let trap = |f: &dyn Fn(f64) -> f64| {
                    pts.windows(2)
                        .map(|w| 0.5 * (w[1].0 - w[0].0) * (f(w[0].1) + f(w[1].1)))
                        .sum::<f64>()
                };
                let span = vec![("from", from), ("to", to)];
                Ok(match stat {
                    MeasStat::Avg => out(trap(&|v| v) / (to - from), span),
                    MeasStat::Integ => out(trap(&|v| v), span),
                    MeasStat::Rms => out((trap(&|v| v * v) / (to - from)).sqrt(), span),
                    MeasStat::Max | MeasStat::Min => {
                        let best = pts
                            .iter()
                            .copied()
                            .reduce(|a, b| {
                                let better = if *stat == MeasStat::Max {
                                    b.1 > a.1
                                } else {
                                    b.1 < a.1
                                };
                                if better {
                                    b
                                } else {
                                    a
                                }
                            })
                            .expect("two points");
                        out(best.1, vec![("at", best.0)])
                    }
                    MeasStat::Pp => {
                        let hi = pts.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
                        let lo = pts.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
                        out(hi - lo, span)
                    }
                })
            }
        }
    }
}

fn interp(times: &[f64], s: &[f64], t: f64) -> f64 {
    let k = times.partition_point(|x| *x < t);
    if k == 0 {
        return s[0];
    }
    if k >= times.len() {
        return s[s.len() - 1];
    }
    let (ta, tb) = (times[k - 1], times[k]);
    if tb == ta {
        return s[k];
    }
    s[k - 1] + (s[k] - s[k - 1]) * (t - ta) / (tb - ta)
}

/// The time of the counted crossing of `c.val`.
fn crossing(times: &[f64], s: &[f64], c: &Cond) -> Result<f64, String> {
    let mut found = Vec::new();
    for k in 1..times.len() {
        if times[k] < c.td {
            continue;
        }
        let (a, b) = (s[k - 1] - c.val, s[k] - c.val);
        let rise = a < 0.0 && b >= 0.0;
        let fall = a > 0.0 && b <= 0.0;
        let hit = match c.crossing {
            Crossing::Rise(_) => rise,
            Crossing::Fall(_) => fall,
            Crossing::Cross(_) => rise || fall,
        };
        if hit {
            let t = times[k - 1] + (times[k] - times[k - 1]) * (-a) / (b - a);
            if t >= c.td {
                found.push(t);
            }
        }
    }
    let (which, n) = match c.crossing {
        Crossing::Rise(n) => ("rise", n),
        Crossing::Fall(n) => ("fall", n),
        Crossing::Cross(n) => ("cross", n),
    };
    let pick = match n {
        Some(n) => found.get(n as usize - 1).copied(),
        None => found.last().copied(),
    };
    pick.ok_or_else(|| {
        format!(
            "{which} {} of {} never happens ({} found)",
            n.map_or("last".to_string(), |n| format!("#{n}")),
            c.val,
            found.len()
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    // A triangle 0 → 2 → 0 over t ∈ [0, 2] sampled every 0.25: every value
    // below is exact for a piecewise-linear signal (linear interpolation and
    // the trapezoidal rule are exact on it), computed by hand.
    fn tri() -> (Vec<f64>, Vec<f64>) {
        let t: Vec<f64> = (0..=8).map(|k| k as f64 * 0.25).collect();
        let v = t.iter().map(|t| 2.0 * (1.0 - (t - 1.0f64).abs())).collect();
        (t, v)
    }
    const P: Probe = Probe {
        pos: Some(0),
        neg: None,
        current: None,
    };
    fn run(kind: Kind) -> Result<Measured, String> {
        let (t, v) = tri();
        Measure {
            name: "m".into(),
            kind,
        }
        .evaluate(&t, &|_| v.clone())
    }
    fn cond(val: f64, crossing: Crossing) -> Cond {
        Cond {
            probe: P,
            val,
            crossing,
            td: 0.0,
        }
    }
    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-12, "{a} vs {b}");
    }

    #[test]
    fn find_at_interpolates() {
        close(run(Kind::FindAt { probe: P, at: 0.6 }).unwrap().value, 1.2);
        assert!(run(Kind::FindAt { probe: P, at: 3.0 }).is_err());
    }

    #[test]
    fn when_counts_rises_falls_and_last() {
        close(
            run(Kind::When(cond(1.0, Crossing::Rise(Some(1)))))
                .unwrap()
                .value,
            0.5,
        );
        close(
            run(Kind::When(cond(1.0, Crossing::Fall(Some(1)))))
                .unwrap()
                .value,
            1.5,
        );
        close(
            run(Kind::When(cond(1.0, Crossing::Cross(Some(2)))))
                .unwrap()
                .value,
            1.5,
        );
        close(
            run(Kind::When(cond(1.0, Crossing::Cross(None))))
                .unwrap()
                .value,
            1.5,
        );
        let e = run(Kind::When(cond(1.0, Crossing::Rise(Some(2))))).unwrap_err();
        assert!(e.contains("rise #2 of 1 never happens (1 found)"), "{e}");
        let mut c = cond(1.0, Crossing::Cross(Some(1)));
        c.td = 1.0;
        close(run(Kind::When(c)).unwrap().value, 1.5);
    }

    #[test]
    fn statistics() {
        let st = |stat, from, to| {
            run(Kind::Stat {
                stat,
                probe: P,
                from,
                to,
            })
            .unwrap()
        };
        close(st(MeasStat::Integ, None, None).value, 2.0);
        close(st(MeasStat::Avg, None, None).value, 1.0);
        // rms: the trapezoidal rule on v² (not exact for the triangle's
        // 2/√3): 0.25·(0.25 + 1 + 2.25 + 2) per half, over 2 s.
        close(
            st(MeasStat::Rms, None, None).value,
            (2.0 * 0.25 * 5.5 / 2.0f64).sqrt(),
        );
        let m = st(MeasStat::Max, None, None);
        assert_eq!((m.value, m.extra.clone()), (2.0, vec![("at", 1.0)]));
        close(st(MeasStat::Min, Some(0.5), Some(1.6)).value, 0.8);
        close(st(MeasStat::Pp, Some(0.5), Some(1.0)).value, 1.0);
        // A window from 0.1 to 0.3: the integral of 2t is t² there.
        close(st(MeasStat::Integ, Some(0.1), Some(0.3)).value, 0.09 - 0.01);
    }

    #[test]
    fn trig_targ_and_ngspice_lines() {
        let m = run(Kind::TrigTarg {
            trig: cond(0.5, Crossing::Rise(Some(1))),
            targ: cond(0.5, Crossing::Fall(Some(1))),
        })
        .unwrap();
        close(m.value, 1.5);
        assert_eq!(
            m.line(),
            "m                   =  1.500000e+00 targ=  1.750000e+00 trig=  2.500000e-01"
        );
        let w = run(Kind::When(cond(1.0, Crossing::Rise(Some(1))))).unwrap();
        assert_eq!(w.line(), "m                   =   5.00000e-01");
        assert_eq!(c_exp(-1.2345e-123), "-1.234500e-123");
        assert_eq!(c_exp(0.0), "0.000000e+00");
    }
}
