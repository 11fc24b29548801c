//! Time-dependent source waveforms: SPICE's PULSE, SIN, EXP and PWL.
//!
//! A waveform is stored as written, with the parameters SPICE fills in from
//! the `.tran` card (a rise time left out or 0 is `tstep`, a pulse width or
//! period left out is `tstop`, …) left open; [`Waveform::resolve`] fills them
//! in. [`Resolved::value`] follows ngspice's `VSRCload`/`ISRCload` formulas,
//! and [`Resolved::next_break`] gives the corners the transient must land on
//! (ngspice's breakpoints): where the waveform's slope jumps.

/// A waveform as written (optional parameters not yet defaulted).
#[derive(Debug, Clone, PartialEq)]
pub enum Waveform {
    /// `PULSE(v1 v2 td tr tf pw per np)`.
    Pulse {
        v1: f64,
        v2: f64,
        td: f64,
        tr: Option<f64>,
        tf: Option<f64>,
        pw: Option<f64>,
        per: Option<f64>,
        /// Number of pulses (ngspice's 8th argument); `None`: unlimited.
        np: Option<f64>,
    },
    /// `SIN(vo va freq td theta phase)`.
    Sin {
        vo: f64,
        va: f64,
        freq: Option<f64>,
        td: f64,
        theta: f64,
        /// Phase in degrees.
        phase: f64,
    },
    /// `EXP(v1 v2 td1 tau1 td2 tau2)`.
    Exp {
        v1: f64,
        v2: f64,
        td1: f64,
        tau1: Option<f64>,
        td2: Option<f64>,
        tau2: Option<f64>,
    },
    /// `PWL(t1 v1 t2 v2 …) [r=tr] [td=delay]`.
    Pwl {
        points: Vec<(f64, f64)>,
        /// Repeat from this time point to the last one, for ever.
        repeat: Option<f64>,
        td: f64,
    },
}

/// A waveform with every parameter known.
#[derive(Debug, Clone, PartialEq)]
pub enum Resolved {
    Pulse {
        v1: f64,
        v2: f64,
        td: f64,
        tr: f64,
        tf: f64,
        pw: f64,
        per: f64,
        np: Option<f64>,
    },
    Sin {
        vo: f64,
        va: f64,
        freq: f64,
        td: f64,
        theta: f64,
        phase: f64,
    },
    Exp {
        v1: f64,
        v2: f64,
        td1: f64,
        tau1: f64,
        td2: f64,
        tau2: f64,
    },
    Pwl {
        points: Vec<(f64, f64)>,
        repeat: Option<f64>,
        td: f64,
    },
}

impl Waveform {
    /// The SPICE keyword.
    pub fn keyword(&self) -> &'static str {
        match self {
            Waveform::Pulse { .. } => "pulse",
            Waveform::Sin { .. } => "sin",
            Waveform::Exp { .. } => "exp",
            Waveform::Pwl { .. } => "pwl",
        }
    }

    /// Fills in SPICE's defaults from the transient's `tstep` and `tstop`.
    pub fn resolve(&self, tstep: f64, tstop: f64) -> Resolved {
        // ngspice replaces a missing *or zero* rise/fall/width/period.
        let or = |v: Option<f64>, d: f64| match v {
            Some(x) if x != 0.0 => x,
            _ => d,
        };
        match self {
            Waveform::Pulse {
                v1,
                v2,
                td,
                tr,
                tf,
                pw,
                per,
                np,
            } => Resolved::Pulse {
                v1: *v1,
                v2: *v2,
                td: *td,
                tr: or(*tr, tstep),
                tf: or(*tf, tstep),
                pw: or(*pw, tstop),
                per: or(*per, tstop),
                np: np.filter(|n| *n > 0.0),
            },
            Waveform::Sin {
                vo,
                va,
                freq,
                td,
                theta,
                phase,
            } => Resolved::Sin {
                vo: *vo,
                va: *va,
                freq: or(*freq, 1.0 / tstop),
                td: *td,
                theta: *theta,
                phase: *phase,
            },
            Waveform::Exp {
                v1,
                v2,
                td1,
                tau1,
                td2,
                tau2,
            } => Resolved::Exp {
                v1: *v1,
                v2: *v2,
                td1: *td1,
                tau1: or(*tau1, tstep),
                td2: or(*td2, td1 + tstep),
                tau2: or(*tau2, tstep),
            },
            Waveform::Pwl { points, repeat, td } => Resolved::Pwl {
                points: points.clone(),
                repeat: *repeat,
                td: *td,
            },
        }
    }

    /// The value at t = 0 (what `op` uses when the card gives no DC value,
    /// as SPICE does). PULSE, EXP and PWL do not depend on `tstep`/`tstop`
    /// there; SIN's value at t ≤ td does not either.
    pub fn initial(&self) -> f64 {
        self.resolve(1.0, 1.0).value(0.0)
    }

    /// The waveform in SPICE syntax (`PULSE(0 1 1e-3 …)`). A parameter
    /// left out is written as 0, which SPICE reads as "the default" (as
    /// `resolve` does).
    pub fn spice(&self) -> String {
        let n = |v: f64| crate::family::num(v);
        let o = |v: &Option<f64>| n(v.unwrap_or(0.0));
        let trim = |mut v: Vec<String>, keep: usize| {
            while v.len() > keep && v.last().is_some_and(|x| x == "0") {
                v.pop();
            }
            v.join(" ")
        };
        match self {
            Waveform::Pulse {
                v1,
                v2,
                td,
                tr,
                tf,
                pw,
                per,
                np,
            } => format!(
                "PULSE({})",
                trim(
                    vec![n(*v1), n(*v2), n(*td), o(tr), o(tf), o(pw), o(per), o(np)],
                    2
                )
            ),
            Waveform::Sin {
                vo,
                va,
                freq,
                td,
                theta,
                phase,
            } => format!(
                "SIN({})",
                trim(
                    vec![n(*vo), n(*va), o(freq), n(*td), n(*theta), n(*phase)],
                    2
                )
            ),
            Waveform::Exp {
                v1,
                v2,
                td1,
                tau1,
                td2,
                tau2,
            } => format!(
                "EXP({})",
                trim(vec![n(*v1), n(*v2), n(*td1), o(tau1), o(td2), o(tau2)], 2)
            ),
            Waveform::Pwl { points, repeat, td } => {
                let pts: Vec<String> = points
                    .iter()
                    .map(|(t, v)| format!("{} {}", n(*t), n(*v)))
                    .collect();
                let mut s = format!("PWL({})", pts.join(" "));
                if let Some(r) = repeat {
                    s.push_str(&format!(" r={}", n(*r)));
                }
                if *td != 0.0 {
                    s.push_str(&format!(" td={}", n(*td)));
                }
                s
            }
        }
    }

    /// Checks the parameters; the message names the offending one.
    pub fn check(&self) -> Result<(), String> {
        let neg = |name: &str, v: Option<f64>| match v {
            Some(x) if x < 0.0 => Err(format!("{name} must be ≥ 0 (got {x})")),
            _ => Ok(()),
        };
        match self {
            Waveform::Pulse {
                td,
                tr,
                tf,
                pw,
                per,
                np,
                ..
            } => {
                neg("td", Some(*td))?;
                neg("tr", *tr)?;
                neg("tf", *tf)?;
                neg("pw", *pw)?;
                neg("per", *per)?;
                neg("np", *np)
            }
            Waveform::Sin { freq, td, .. } => {
                neg("freq", *freq)?;
                neg("td", Some(*td))
            }
            Waveform::Exp {
                td1,
                tau1,
                td2,
                tau2,
                ..
            } => {
                neg("td1", Some(*td1))?;
                neg("tau1", *tau1)?;
                neg("td2", *td2)?;
                neg("tau2", *tau2)
            }
            Waveform::Pwl { points, repeat, td } => {
                if points.is_empty() {
                    return Err("pwl needs at least one (time, value) pair".into());
                }
                for w in points.windows(2) {
                    if !(w[1].0 >= w[0].0) {
                        return Err(format!(
                            "pwl times must not decrease ({} after {})",
                            w[1].0, w[0].0
                        ));
                    }
                }
                if points[0].0 < 0.0 {
                    return Err(format!("pwl times must be ≥ 0 (got {})", points[0].0));
                }
                if let Some(r) = repeat {
                    let last = points[points.len() - 1].0;
                    if !points.iter().any(|p| p.0 == *r) || *r >= last {
                        return Err(format!(
                            "r={r} must be one of the pwl time points before the last ({last})"
                        ));
                    }
                }
                neg("td", Some(*td))
            }
        }
    }
}

impl Resolved {
    /// The waveform's value at time `t`, as ngspice computes it.
    pub fn value(&self, t: f64) -> f64 {
        match *self {
            Resolved::Pulse {
                v1,
                v2,
                td,
                tr,
                tf,
                pw,
                per,
                np,
            } => {
                let mut time = t - td;
                if time > per {
                    let k = (time / per).floor();
                    if np.is_some_and(|n| k >= n) {
                        return v1;
                    }
                    time -= per * k;
                }
                if time <= 0.0 || time >= tr + pw + tf {
                    v1
                } else if time >= tr && time <= tr + pw {
                    v2
                } else if time < tr {
                    v1 + (v2 - v1) * time / tr
                } else {
                    v2 + (v1 - v2) * (time - (tr + pw)) / tf
                }
            }
            Resolved::Sin {
                vo,
                va,
                freq,
                td,
                theta,
                phase,
            } => {
                let time = t - td;
                let ph = phase.to_radians();
                if time <= 0.0 {
                    vo + va * ph.sin()
                } else {
                    vo + va
                        * (2.0 * std::f64::consts::PI * freq * time + ph).sin()
                        * (-time * theta).exp()
                }
            }
            Resolved::Exp {
                v1,
                v2,
                td1,
                tau1,
                td2,
                tau2,
            } => {
                if t <= td1 {
                    v1
                } else if t <= td2 {
                    v1 + (v2 - v1) * (1.0 - (-(t - td1) / tau1).exp())
                } else {
                    v1 + (v2 - v1) * (1.0 - (-(t - td1) / tau1).exp())
                        + (v1 - v2) * (1.0 - (-(t - td2) / tau2).exp())
                }
            }
            Resolved::Pwl {
                ref points,
                repeat,
                td,
            } => {
                let time = pwl_time(points, repeat, t - td);
                pwl_at(points, time)
            }
        }
    }

    /// The first corner strictly after `t` (beyond `t + eps`), if any.
    pub fn next_break(&self, t: f64, eps: f64) -> Option<f64> {
        let after = t + eps;
        match *self {
            Resolved::Pulse {
                td,
                tr,
                tf,
                pw,
                per,
                np,
                ..
            } => {
                let corners = [0.0, tr, tr + pw, tr + pw + tf];
                let k0 = if after <= td {
                    0.0
                } else {
                    ((after - td) / per).floor()
                };
                // This period and the next one always contain a corner.
                for k in [k0, k0 + 1.0] {
                    if np.is_some_and(|n| k >= n) {
                        return None;
                    }
                    for c in corners {
                        if c > per {
                            continue;
                        }
                        let b = td + k * per + c;
                        if b > after {
                            return Some(b);
                        }
                    }
                }
                None
            }
            Resolved::Sin { td, .. } => (td > after).then_some(td),
            Resolved::Exp { td1, td2, .. } => [td1, td2].into_iter().find(|&b| b > after),
            Resolved::Pwl {
                ref points,
                repeat,
                td,
            } => {
                let first = points.iter().map(|p| p.0 + td).find(|&b| b > after);
                if first.is_some() {
                    return first;
                }
                let r = repeat?;
                let last = points[points.len() - 1].0;
                let per = last - r;
                // Corners of later repetitions: r + k·per + (p − r).
                let local = after - td - r;
                let k = (local / per).floor();
                for kk in [k, k + 1.0] {
                    for p in points.iter().filter(|p| p.0 > r) {
                        let b = td + r + kk * per + (p.0 - r);
                        if b > after {
                            return Some(b);
                        }
                    }
                }
                None
            }
        }
    }
}

/// Time inside the PWL table for a repeating waveform.
fn pwl_time(points: &[(f64, f64)], repeat: Option<f64>, time: f64) -> f64 {
    let last = points[points.len() - 1].0;
    match repeat {
        Some(r) if time > last && last > r => r + (time - r) % (last - r),
        _ => time,
    }
}

fn pwl_at(points: &[(f64, f64)], time: f64) -> f64 {
    if time <= points[0].0 {
        return points[0].1;
    }
    let k = points.partition_point(|p| p.0 <= time);
    if k >= points.len() {
        return points[points.len() - 1].1;
    }
    let (t0, v0) = points[k - 1];
    let (t1, v1) = points[k];
    if t1 == t0 {
        return v1;
    }
    v0 + (v1 - v0) * (time - t0) / (t1 - t0)
}

#[cfg(test)]
mod tests {
    use super::*;

    // The expected values below are the formulas' exact values at corners
    // and midpoints, computed by hand; 1e-12 allows for rounding only.
    fn close(a: f64, b: f64) {
        assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()), "{a} vs {b}");
    }

    #[test]
    fn pulse_corners_and_between() {
        let w = Waveform::Pulse {
            v1: 0.0,
            v2: 5.0,
            td: 1.0,
            tr: Some(1.0),
            tf: Some(2.0),
            pw: Some(3.0),
            per: Some(10.0),
            np: None,
        }
        .resolve(0.1, 100.0);
        for (t, v) in [
            (0.0, 0.0),
            (1.0, 0.0),
            (1.5, 2.5),
            (2.0, 5.0),
            (3.5, 5.0),
            (5.0, 5.0),
            (6.0, 2.5),
            (7.0, 0.0),
            (9.0, 0.0),
            (11.5, 2.5), // second period
            (15.0, 5.0),
            (16.0, 2.5),
        ] {
            close(w.value(t), v);
        }
        let bs: Vec<f64> = std::iter::successors(w.next_break(0.0, 0.0), |&b| w.next_break(b, 0.0))
            .take(8)
            .collect();
        assert_eq!(bs, vec![1.0, 2.0, 5.0, 7.0, 11.0, 12.0, 15.0, 17.0]);
    }

    #[test]
    fn pulse_defaults_and_count() {
        // Zero tr/tf become tstep; pw/per left out become tstop (ngspice).
        let w = Waveform::Pulse {
            v1: 1.0,
            v2: -1.0,
            td: 0.0,
            tr: Some(0.0),
            tf: None,
            pw: Some(0.5),
            per: Some(2.0),
            np: Some(2.0),
        }
        .resolve(0.1, 10.0);
        close(w.value(0.05), 0.0);
        close(w.value(0.1), -1.0);
        close(w.value(0.65), 0.0);
        close(w.value(2.05), 0.0); // second pulse
        close(w.value(4.3), 1.0); // np = 2: no third pulse
        assert_eq!(w.next_break(3.0, 0.0), None);
        let d = Waveform::Pulse {
            v1: 0.0,
            v2: 1.0,
            td: 0.0,
            tr: None,
            tf: None,
            pw: None,
            per: None,
            np: None,
        }
        .resolve(0.01, 1.0);
        close(d.value(0.005), 0.5);
        close(d.value(0.5), 1.0);
    }

    #[test]
    fn sin_values() {
        let w = Waveform::Sin {
            vo: 1.0,
            va: 2.0,
            freq: Some(0.25),
            td: 1.0,
            theta: 0.0,
            phase: 30.0,
        }
        .resolve(0.1, 10.0);
        close(w.value(0.5), 1.0 + 2.0 * 0.5); // before td: vo + va·sin(phase)
        close(
            w.value(2.0),
            1.0 + 2.0 * (std::f64::consts::FRAC_PI_2 + 30f64.to_radians()).sin(),
        );
        assert_eq!(w.next_break(0.0, 0.0), Some(1.0));
        assert_eq!(w.next_break(1.0, 0.0), None);
        let damped = Waveform::Sin {
            vo: 0.0,
            va: 1.0,
            freq: None,
            td: 0.0,
            theta: 2.0,
            phase: 0.0,
        }
        .resolve(0.1, 4.0);
        // freq defaults to 1/tstop: a quarter period at t = 1.
        close(damped.value(1.0), (-2.0f64).exp());
    }

    #[test]
    fn exp_values() {
        let w = Waveform::Exp {
            v1: 0.0,
            v2: 1.0,
            td1: 1.0,
            tau1: Some(2.0),
            td2: Some(3.0),
            tau2: Some(0.5),
        }
        .resolve(0.1, 10.0);
        close(w.value(1.0), 0.0);
        close(w.value(3.0), 1.0 - (-1.0f64).exp());
        close(
            w.value(4.0),
            1.0 - (-1.5f64).exp() - (1.0 - (-2.0f64).exp()),
        );
        assert_eq!(w.next_break(0.0, 0.0), Some(1.0));
        assert_eq!(w.next_break(1.0, 0.0), Some(3.0));
        assert_eq!(w.next_break(3.0, 0.0), None);
        // td2 defaults to td1 + tstep.
        let d = Waveform::Exp {
            v1: 0.0,
            v2: 1.0,
            td1: 0.0,
            tau1: None,
            td2: None,
            tau2: None,
        }
        .resolve(0.5, 10.0);
        close(d.value(0.5), 1.0 - (-1.0f64).exp());
    }

    #[test]
    fn spice_text_reads_back() {
        let w = Waveform::Pulse {
            v1: 0.0,
            v2: 5.0,
            td: 1e-3,
            tr: None,
            tf: Some(2e-6),
            pw: None,
            per: None,
            np: None,
        };
        assert_eq!(w.spice(), "PULSE(0 5 1e-3 0 2e-6)");
        let p = Waveform::Pwl {
            points: vec![(0.0, 0.0), (1e-3, 1.0)],
            repeat: Some(0.0),
            td: 0.5,
        };
        assert_eq!(p.spice(), "PWL(0 0 1e-3 1) r=0 td=0.5");
    }

    #[test]
    fn pwl_values_and_repeat() {
        let pts = vec![(0.0, 0.0), (1.0, 2.0), (2.0, 2.0), (3.0, -1.0)];
        let w = Waveform::Pwl {
            points: pts.clone(),
            repeat: None,
            td: 0.5,
        }
        .resolve(0.1, 10.0);
        close(w.value(0.2), 0.0);
        close(w.value(1.0), 1.0);
        close(w.value(2.0), 2.0);
        close(w.value(3.0), 0.5);
        close(w.value(9.0), -1.0);
        assert_eq!(w.next_break(0.5, 0.0), Some(1.5));
        assert_eq!(w.next_break(3.5, 0.0), None);
        let r = Waveform::Pwl {
            points: pts,
            repeat: Some(1.0),
            td: 0.0,
        };
        r.check().unwrap();
        let r = r.resolve(0.1, 10.0);
        // Repeats the part from t = 1 to 3 (period 2).
        close(r.value(3.5), 2.0); // = value at 1.5
        close(r.value(4.5), 0.5); // = value at 2.5
        close(r.value(4.9), -0.7); // = value at 2.9
        close(r.value(5.25), 2.0); // = value at 1.25
        let bs: Vec<f64> = std::iter::successors(r.next_break(2.5, 0.0), |&b| r.next_break(b, 0.0))
            .take(4)
            .collect();
        assert_eq!(bs, vec![3.0, 4.0, 5.0, 6.0]);
        let bad = Waveform::Pwl {
            points: vec![(0.0, 0.0), (1.0, 1.0)],
            repeat: Some(0.5),
            td: 0.0,
        };
        assert!(bad.check().unwrap_err().contains("r=0.5"));
    }
}
