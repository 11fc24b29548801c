//! Progress on stderr (indicatif): only when stderr is a terminal and
//! `--quiet` is not given; never in a pipe or a log file.
//!
//! - [`bar`]: a bar with ETA for sweeps (points) and transients (time).
//! - [`OpDisplay`]: the operating point's line — the strategy, its Newton
//!   iteration and the KCL residual, with a bar and ETA while the amount of
//!   work is known (gmin stepping, source stepping) and a spinner otherwise.
//!   It appears only once the solve has run for [`OP_DELAY`], so a quick op
//!   (almost every deck below 10⁴ nodes) prints nothing.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use sncircuit_solve::op::{Progress, Strategy};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// Whether progress may be drawn: stderr is a terminal and not `--quiet`.
fn wanted(quiet: bool) -> bool {
    !quiet && std::io::stderr().is_terminal()
}

/// Units of the bar: a transient's fraction of [tstart, tstop] in 1/1000,
/// or a sweep's points.
pub fn bar(len: u64, what: &str, quiet: bool) -> ProgressBar {
    if !wanted(quiet) {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
    let style = ProgressStyle::with_template(&format!(
        "{what} [{{bar:40}}] {{percent:>3}}% {{msg}} ETA {{eta}}"
    ))
    .unwrap_or_else(|_| ProgressStyle::default_bar())
    .progress_chars("=> ");
    pb.set_style(style);
    pb
}

/// How long an operating point runs before its progress line appears
/// (`SNCIRCUIT_PROGRESS_DELAY_MS` overrides it: 0 shows it at once).
pub const OP_DELAY: Duration = Duration::from_millis(700);

fn op_delay() -> Duration {
    std::env::var("SNCIRCUIT_PROGRESS_DELAY_MS")
        .ok()
        .and_then(|v| v.trim().parse::<u64>().ok())
        .map(Duration::from_millis)
        .unwrap_or(OP_DELAY)
}

/// Units of the operating point's bar: the fraction done in 1/1000.
const OP_UNITS: u64 = 1000;

/// The operating point's progress line (see the module overview). Fed by
/// the solver's observer ([`sncircuit_solve::op::Dc::observe`]).
pub struct OpDisplay {
    pb: ProgressBar,
    start: Instant,
    delay: Duration,
    enabled: bool,
    shown: bool,
    /// The strategy and whether it is drawn as a bar (else a spinner).
    mode: Option<(Strategy, bool)>,
}

impl OpDisplay {
    /// A display that stays hidden unless stderr is a terminal and not
    /// `quiet`, and until the solve has run for [`OP_DELAY`] (or
    /// `SNCIRCUIT_PROGRESS_DELAY_MS`).
    pub fn new(quiet: bool) -> OpDisplay {
        OpDisplay {
            pb: ProgressBar::hidden(),
            start: Instant::now(),
            delay: op_delay(),
            enabled: wanted(quiet),
            shown: false,
            mode: None,
        }
    }

    /// A handle on the line, to clear it when the solve ends.
    pub fn handle(&self) -> ProgressBar {
        self.pb.clone()
    }

    /// Shows what the solver reports.
    pub fn update(&mut self, p: &Progress) {
        if !self.enabled {
            return;
        }
        if !self.shown && self.start.elapsed() < self.delay {
            return;
        }
        let as_bar = p.fraction.is_some();
        if self.mode != Some((p.strategy, as_bar)) {
            self.mode = Some((p.strategy, as_bar));
            let template = if as_bar {
                "op {prefix} [{bar:30}] {percent:>3}% {msg} ETA {eta}"
            } else {
                "op {spinner} {prefix}: {msg} ({elapsed})"
            };
            let style = ProgressStyle::with_template(template)
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> ");
            self.pb.set_style(style);
            self.pb.set_length(OP_UNITS);
            self.pb.set_position(0);
            self.pb.reset_eta();
            self.pb.set_prefix(p.strategy.name());
        }
        if let Some(f) = p.fraction {
            self.pb
                .set_position((f.clamp(0.0, 1.0) * OP_UNITS as f64) as u64);
        }
        let lambda = match (p.strategy, p.fraction) {
            (Strategy::SourceStepping, Some(f)) => format!(", λ = {f:.3}"),
            _ => String::new(),
        };
        if p.iterations == 0 {
            self.pb.set_message(format!("starting{lambda}"));
        } else {
            self.pb.set_message(format!(
                "iteration {}, KCL residual {:.2e} A{lambda}",
                p.iterations, p.residual
            ));
        }
        if !self.shown {
            // Styled and filled first: the line never shows indicatif's default.
            self.shown = true;
            self.pb.set_draw_target(ProgressDrawTarget::stderr());
            self.pb.enable_steady_tick(Duration::from_millis(120));
        }
    }
}
