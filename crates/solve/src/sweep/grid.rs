//! The sample values of a sweep ([`grid`]) and why a request has none
//! ([`GridError`]). The messages name no command-line flags: a front end
//! that takes the step and the point count as options says so itself.

use sncircuit_model::family::num;

/// The most sample points a sweep may have.
pub const MAX_POINTS: usize = 10_000_000;

/// Why [`grid`] refused a sweep request.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GridError {
    /// A bound is infinite or not a number.
    #[error("the sweep bounds must be finite numbers")]
    NonFiniteBounds,
    /// The step is not a positive finite number.
    #[error("the step {} must be a positive number", num(*step))]
    BadStep {
        /// The step asked for.
        step: f64,
    },
    /// The step gives more than [`MAX_POINTS`] points.
    #[error(
        "the sweep from {} to {} with step {} would have {} points (limit 10^7); use a larger step",
        num(*start), num(*stop), num(*step), point_count(*count)
    )]
    TooManySteps {
        /// The first value.
        start: f64,
        /// The last value.
        stop: f64,
        /// The step asked for.
        step: f64,
        /// The number of points it would give (may be infinite).
        count: f64,
    },
    /// The step is below the spacing of f64 at the bounds: values would repeat.
    #[error(
        "the step {} is below the resolution of a double at {}; use a larger step",
        num(*step), num(*at)
    )]
    StepBelowResolution {
        /// The step asked for.
        step: f64,
        /// The larger bound in magnitude.
        at: f64,
    },
    /// Zero points asked for.
    #[error("a sweep needs at least 1 point")]
    NoPoints,
    /// More than [`MAX_POINTS`] points asked for.
    #[error("a sweep is limited to 10^7 points")]
    TooManyPoints,
}

/// A point count for messages: `1.000e8`, or "infinitely many".
pub fn point_count(count: f64) -> String {
    if count.is_finite() {
        format!("{count:.3e}")
    } else {
        "infinitely many".into()
    }
}

/// Rounds `v` to a few digits below the grid spacing `h`, so that
/// `0 + 94·0.01` prints as 0.94 (the grid's intent) rather than
/// 0.9400000000000001.
fn tidy(v: f64, h: f64) -> f64 {
    if !(h > 0.0) || !v.is_finite() {
        return v;
    }
    let digits = (3.0 - h.log10().floor()).clamp(0.0, 15.0) as usize;
    let r: f64 = format!("{v:.digits$}").parse().unwrap_or(v);
    if (r - v).abs() <= 1e-9 * h {
        r
    } else {
        v
    }
}

/// Sample points for a sweep: `points` evenly spaced values from start to
/// stop (201 when neither is given), or values `start + k·step` up to stop.
pub fn grid(
    start: f64,
    stop: f64,
    points: Option<usize>,
    step: Option<f64>,
) -> Result<Vec<f64>, GridError> {
    if !start.is_finite() || !stop.is_finite() {
        return Err(GridError::NonFiniteBounds);
    }
    if let Some(h) = step {
        return stepped(start, stop, h);
    }
    let n = points.unwrap_or(201);
    if n == 0 {
        return Err(GridError::NoPoints);
    }
    if n > MAX_POINTS {
        return Err(GridError::TooManyPoints);
    }
    if n == 1 {
        return Ok(vec![start]);
    }
    // start·(1 − t) + stop·t stays finite when stop − start overflows.
    let m = (n - 1) as f64;
    let lerp = |k: f64| {
        if (stop - start).is_finite() {
            start + (stop - start) * k / m
        } else {
            start * (1.0 - k / m) + stop * (k / m)
        }
    };
    let h = (stop / 2.0 - start / 2.0).abs() * 2.0 / (n - 1) as f64;
    let mut v: Vec<f64> = (0..n).map(|k| tidy(lerp(k as f64), h)).collect();
    v[0] = start;
    v[n - 1] = stop;
    Ok(v)
}

/// The values `start + k·h` up to `stop` (which is always the last).
fn stepped(start: f64, stop: f64, h: f64) -> Result<Vec<f64>, GridError> {
    if !(h > 0.0) || !h.is_finite() {
        return Err(GridError::BadStep { step: h });
    }
    // Count the points in f64 first: `span / h` can be 1e308 or infinite
    // (the span of -1e308..1e308 overflows), and `as usize` saturates, so
    // the limit must be checked before anything is converted or allocated.
    let span = (stop - start).abs();
    let count = span / h + 1e-9;
    if !count.is_finite() || count.floor() + 1.0 > MAX_POINTS as f64 {
        return Err(GridError::TooManySteps {
            start,
            stop,
            step: h,
            count: count.floor() + 1.0,
        });
    }
    let n = count.floor() as usize + 1;
    // A step below the spacing of f64 at the bounds would repeat values.
    let big = start.abs().max(stop.abs());
    if n > 1 && big + h == big {
        return Err(GridError::StepBelowResolution { step: h, at: big });
    }
    let s = if stop >= start { h } else { -h };
    let mut v: Vec<f64> = (0..n).map(|k| tidy(start + k as f64 * s, h)).collect();
    if (v[n - 1] - stop).abs() > 1e-9 * h {
        v.push(stop);
    } else {
        v[n - 1] = stop;
    }
    Ok(v)
}

#[cfg(test)]
mod grid_tests {
    use super::{grid, GridError};

    /// Steps so small that the point count overflows usize (or is infinite)
    /// used to wrap in `as usize` and index out of bounds; they must be
    /// refused by the 10^7 limit with a short message.
    #[test]
    fn tiny_steps_and_huge_spans_are_refused() {
        for (a, b, h) in [
            (-1.0, 1.0, 1e-300),
            (-1.0, 1.0, 1e-19),
            (-1.0, 1.0, 5e-324),
            (-1e308, 1e308, 1.0),
            (0.0, 1.0, 1e-7),
        ] {
            let e = grid(a, b, None, Some(h)).expect_err("over the limit");
            assert!(matches!(e, GridError::TooManySteps { .. }), "{e:?}");
            let e = e.to_string();
            assert!(e.contains("limit 10^7"), "{e}");
            assert!(e.len() < 200, "message not bounded: {e}");
        }
    }

    /// A step below the f64 spacing at the bounds would repeat values.
    #[test]
    fn step_below_resolution_is_refused() {
        let e = grid(1e20, 1e20 + 1e5, None, Some(1.0)).expect_err("below ulp");
        assert!(
            matches!(e, GridError::StepBelowResolution { step, at } if step == 1.0 && at == 1e20 + 1e5),
            "{e:?}"
        );
        assert!(e.to_string().contains("resolution"), "{e}");
    }

    /// The messages are the library's: they name no command-line flag.
    #[test]
    fn messages_name_no_flags() {
        for e in [
            grid(0.0, 1.0, None, Some(-1.0)),
            grid(0.0, 1.0, None, Some(1e-9)),
            grid(1e20, 1e20 + 1e5, None, Some(1.0)),
            grid(0.0, 1.0, Some(0), None),
            grid(0.0, 1.0, Some(super::MAX_POINTS + 1), None),
            grid(f64::NAN, 1.0, None, None),
        ] {
            let m = e.expect_err("refused").to_string();
            assert!(!m.contains("--"), "{m}");
        }
    }

    /// Evenly spaced points across a span that overflows f64 stay finite,
    /// ordered and end exactly at the bounds.
    #[test]
    fn points_across_an_overflowing_span_are_finite() {
        let v = grid(-1e308, 1e308, Some(5), None).unwrap();
        assert_eq!(v.len(), 5);
        assert_eq!((v[0], v[4]), (-1e308, 1e308));
        assert!(v.iter().all(|x| x.is_finite()), "{v:?}");
        assert!(v.windows(2).all(|w| w[0] < w[1]), "{v:?}");
        assert_eq!(v[2], 0.0);
    }

    /// The limit itself: exactly 10^7 points is allowed (0..=9 999 999).
    #[test]
    fn the_limit_is_inclusive() {
        assert_eq!(
            grid(0.0, 9_999_999.0, None, Some(1.0)).unwrap().len(),
            10_000_000
        );
        assert_eq!(
            grid(0.0, 10_000_000.0, None, Some(1.0)),
            Err(GridError::TooManySteps {
                start: 0.0,
                stop: 10_000_000.0,
                step: 1.0,
                count: 10_000_001.0
            })
        );
    }
}
