//! Time per stage of a step, for `plumesph bench --stages`: where a step's time goes, on either
//! backend. Off by default, when a lap costs one branch. The CPU's laps are wall time. On a GPU
//! whose device writes timestamps inside an encoder, each stage's time is the device's own, measured
//! inside the step's one submission ([`StageClock::add`]); elsewhere a lap submits the stages recorded
//! so far and waits for the device, so each stage's time is its device time plus one submission (tens
//! of microseconds), and a step timed this way is slower than an unprofiled one.

use super::plan::Stage;
use std::time::Instant;

#[derive(Debug, Default)]
pub struct StageClock {
    on: bool,
    last: Option<Instant>,
    steps: u64,
    /// Seconds per stage, summed over the timed steps, in the order the stages first ran.
    totals: Vec<(Stage, f64)>,
    /// How the laps were measured, when not by the host's wall clock.
    pub device_timed: bool,
}

impl StageClock {
    /// Starts timing from the next step, forgetting what was timed before.
    pub fn start(&mut self) {
        *self = StageClock { on: true, ..Default::default() };
    }

    pub fn is_on(&self) -> bool {
        self.on
    }

    /// At the start of a step.
    #[inline]
    pub fn begin_step(&mut self) {
        if self.on {
            self.steps += 1;
            self.last = Some(Instant::now());
        }
    }

    /// The stage that ran since the last lap (or the step's start) ends now.
    #[inline]
    pub fn lap(&mut self, stage: Stage) {
        if !self.on {
            return;
        }
        let now = Instant::now();
        let seconds = self.last.map_or(0.0, |t| (now - t).as_secs_f64());
        self.last = Some(now);
        self.add(stage, seconds);
    }

    /// A stage's time as the device measured it (its timestamps), in place of a lap.
    pub fn add(&mut self, stage: Stage, seconds: f64) {
        if !self.on {
            return;
        }
        match self.totals.iter_mut().find(|(name, _)| *name == stage) {
            Some((_, total)) => *total += seconds,
            None => self.totals.push((stage, seconds)),
        }
    }

    /// How the stages were timed, for the tables.
    pub fn method(&self) -> &'static str {
        if self.device_timed { "device timestamps, one submission per step" } else { "wall time" }
    }

    /// Mean seconds per step of each stage, in the order they ran.
    pub fn per_step(&self) -> Vec<(&'static str, f64)> {
        let steps = self.steps.max(1) as f64;
        self.totals.iter().map(|&(stage, total)| (stage.name(), total / steps)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn laps_are_averaged_per_step_and_keep_their_order() {
        let mut clock = StageClock::default();
        clock.begin_step();
        clock.lap(Stage::Bin);
        assert!(clock.per_step().is_empty(), "a clock that was not started records nothing");
        clock.start();
        for _ in 0..2 {
            clock.begin_step();
            std::thread::sleep(std::time::Duration::from_millis(20));
            clock.lap(Stage::Rates);
            clock.lap(Stage::Kick);
        }
        let times = clock.per_step();
        assert_eq!(times.iter().map(|t| t.0).collect::<Vec<_>>(), ["rates", "kick"]);
        // The sleep is a lower bound on the stage's time; the empty stage takes far less (the bound
        // leaves room for the thread being descheduled between two laps on a loaded machine).
        assert!(times[0].1 >= 0.020, "{times:?}");
        assert!(times[1].1 < 0.010, "{times:?}");
    }
}
