//! Advancing a solver in time, written once for both backends and every command: the [`Stepper`]
//! trait both solvers implement, and the rule that lands a step on a target time (a snapshot, the
//! end of a run) without stretching it past its stable length.

use super::guard::BlowUp;
use crate::output::Snapshot;
use crate::scene::DtLimit;
use anyhow::Result;

/// What a time loop needs of a solver, CPU or GPU.
pub trait Stepper {
    fn time(&self) -> f64;
    fn step(&self) -> u64;
    /// The stable time step for the next step, and the limit that sets it.
    fn dt(&self) -> (f64, DtLimit);
    fn particles(&self) -> usize;
    /// Outer error: the device failed; inner: the step guard stopped the run.
    fn advance(&mut self, dt: f64) -> Result<Result<(), BlowUp>>;
    fn snapshot(&self) -> Result<Snapshot>;
    /// Over several ranks: what the ranks sent each other per step, as the run's last line says it
    /// (a collective: every rank calls it). None on one rank.
    fn exchange_report(&self) -> Option<String> {
        None
    }

    /// Steps towards `target` (landing on it: [`step_towards`]) until it is reached or `max_steps`
    /// steps are taken, telling `each` about every step once it has run, the one that stops the run
    /// included. A backend may run several steps ahead of the host (the GPU chooses its time step on
    /// the device), so `each` may hear of a step after later ones have run.
    fn advance_towards(
        &mut self,
        target: f64,
        t_end: f64,
        max_steps: u64,
        each: &mut dyn FnMut(StepDone),
    ) -> Result<Result<(), BlowUp>> {
        one_step_at_a_time(self, target, t_end, max_steps, each)
    }
}

/// `Stepper::advance_towards` for a solver the host waits for at every step: each step's dt is
/// chosen from the stable step the one before left.
pub fn one_step_at_a_time<S: Stepper + ?Sized>(
    s: &mut S,
    target: f64,
    t_end: f64,
    max_steps: u64,
    each: &mut dyn FnMut(StepDone),
) -> Result<Result<(), BlowUp>> {
    for _ in 0..max_steps {
        let (stable, limit) = s.dt();
        let dt = step_towards(s.time(), stable, target, t_end);
        let verdict = s.advance(dt)?;
        each(StepDone { time: s.time(), step: s.step(), dt, stable, limit, next: s.dt() });
        if verdict.is_err() {
            return Ok(verdict);
        }
        if reached(s.time(), stable, target, t_end) {
            break;
        }
    }
    Ok(Ok(()))
}

/// A step as a time loop hears of it once it has run.
#[derive(Clone, Copy, Debug)]
pub struct StepDone {
    /// The time and step count after it.
    pub time: f64,
    pub step: u64,
    pub dt: f64,
    /// The stable step dt was chosen from (dt itself unless the step landed on a target), and its limit.
    pub stable: f64,
    pub limit: DtLimit,
    /// The stable step for the next step, and its limit.
    pub next: (f64, DtLimit),
}

/// How close to an end time counts as there (its rounding slack): relative to the time, so that a scene
/// in small units (t_end = 1e-9 s) takes all its steps, which an absolute slack would cut short.
pub fn end_slack(t: f64) -> f64 {
    1e-12 * t.abs()
}

/// Whether a solver at `time` has not yet reached `t_end`.
pub fn before(time: f64, t_end: f64) -> bool {
    time < t_end - end_slack(t_end)
}

/// The step to take from `time` towards `target` (a snapshot time or the end, `t_end`): the stable
/// step, or the rest of the way when the stable step would reach or pass the target. The landing slack
/// is `end_slack(t_end)`, never more than a millionth of a step, so that a huge end time cannot
/// stretch a step past its stable limit.
pub fn step_towards(time: f64, stable: f64, target: f64, t_end: f64) -> f64 {
    if time + stable > target - landing_slack(stable, t_end) { target - time } else { stable }
}

/// Whether a step that ended at `time` has reached `target` (within the landing slack).
pub fn reached(time: f64, stable: f64, target: f64, t_end: f64) -> bool {
    time >= target - landing_slack(stable, t_end)
}

fn landing_slack(stable: f64, t_end: f64) -> f64 {
    end_slack(t_end).min(1e-6 * stable)
}

/// Advances to time `t` exactly (the last step shortened to land on it): the sweeps' and tests' loop
/// (the run's own loop also writes snapshots and progress, with the same landing rule).
pub fn advance_to(s: &mut (impl Stepper + ?Sized), t: f64) -> Result<Result<(), BlowUp>> {
    while before(s.time(), t) {
        if let Err(b) = s.advance_towards(t, t, u64::MAX, &mut |_| {})? {
            return Ok(Err(b));
        }
    }
    Ok(Ok(()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_lands_on_its_target_and_is_never_stretched() {
        // Well short of the target: the stable step.
        assert_eq!(step_towards(0.0, 0.1, 1.0, 1.0), 0.1);
        // Passing it: the rest of the way.
        assert_eq!(step_towards(0.95, 0.1, 1.0, 1.0), 1.0 - 0.95);
        // Within the slack of reaching it: the rest, a hair longer than stable at most.
        let time = 1.0 - 0.1 - 1e-13;
        let dt = step_towards(time, 0.1, 1.0, 1.0);
        assert_eq!(dt, 1.0 - time);
        assert!(dt - 0.1 <= 1e-12);
        // A huge end time does not widen the slack past a millionth of the step.
        let dt = step_towards(0.0, 1e-3, 1e300, 1e300);
        assert_eq!(dt, 1e-3);
        assert!(reached(1.0 - 1e-13, 0.1, 1.0, 1.0) && !reached(0.99, 0.1, 1.0, 1.0));
        assert!(before(0.5, 1.0) && !before(1.0 - 1e-13, 1.0));
    }
}
