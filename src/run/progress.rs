//! The run's progress: a bar on a terminal, a line every 10 s otherwise.

use crate::scene::DtLimit;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

const TICKS: u64 = 1_000_000;

/// Progress: a bar on a terminal, a plain line every 10 s otherwise.
pub(super) struct Progress {
    bar: Option<ProgressBar>,
    plain: bool,
    t0: f64,
    t_end: f64,
    last_line: std::cell::Cell<Instant>,
}

impl Progress {
    pub(super) fn new(enabled: bool, t0: f64, t_end: f64) -> Self {
        let terminal = std::io::stderr().is_terminal();
        let bar = (enabled && terminal).then(|| {
            let bar = ProgressBar::new(TICKS);
            bar.set_style(
                ProgressStyle::with_template("{bar:40} {msg} [{elapsed_precise}, {eta} left]")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            bar
        });
        Progress { bar, plain: enabled && !terminal, t0, t_end, last_line: std::cell::Cell::new(Instant::now()) }
    }

    /// `dt`: the next step's stable time step and the limit that sets it (shown with the progress).
    pub(super) fn update(&self, t: f64, steps: u64, wall: &Instant, dt: (f64, DtLimit)) {
        let frac = ((t - self.t0) / (self.t_end - self.t0).max(1e-300)).clamp(0.0, 1.0);
        let rate = steps as f64 / wall.elapsed().as_secs_f64().max(1e-9);
        if let Some(bar) = &self.bar {
            if steps % 16 == 0 || frac >= 1.0 {
                bar.set_position((frac * TICKS as f64) as u64);
                bar.set_message(format!(
                    "t = {t:.4e} / {:.4e}, {rate:.1} steps/s, dt {:.3e} ({})",
                    self.t_end,
                    dt.0,
                    dt.1.short()
                ));
            }
        } else if self.plain && self.last_line.get().elapsed() > Duration::from_secs(10) {
            self.last_line.set(Instant::now());
            let left = wall.elapsed().as_secs_f64() * (1.0 - frac) / frac.max(1e-9);
            eprintln!(
                "t = {t:.4e} / {:.4e} ({:.1} %), {steps} steps, {rate:.1} steps/s, about {:.0} s left; dt {:.3e} set by {}",
                self.t_end,
                100.0 * frac,
                crate::scene::Num(left),
                dt.0,
                dt.1.short()
            );
        }
    }

    pub(super) fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
