//! The stepping of a run and the observers that watch it. [`drive`] advances a simulation from
//! output time to output time of a [`FrameTimes`] schedule and tells every [`Observer`] what
//! happened: the start, each step, each output time, an interruption or a failure. Writing
//! files, recording errors and showing progress are observers; the loop knows none of them.

use anyhow::{Result, bail};
use rsph_solver::{DynSimulation, SolverError};

/// Something that watches a run. Every method has a default that does nothing.
pub(crate) trait Observer {
    /// Before the first step of this process: the initial state, or the state restored from a
    /// checkpoint (`restarted`).
    fn start(&mut self, _sim: &dyn DynSimulation, _restarted: bool) -> Result<()> {
        Ok(())
    }
    /// After each step, of size `dt`.
    fn step(&mut self, _sim: &dyn DynSimulation, _dt: f64) -> Result<()> {
        Ok(())
    }
    /// At output time `k` of the schedule (1-based; `last` at the final time).
    fn frame(&mut self, _sim: &dyn DynSimulation, _k: usize, _last: bool) -> Result<()> {
        Ok(())
    }
    /// When the run stops at its step limit, before the final time.
    fn interrupted(&mut self, _sim: &dyn DynSimulation) -> Result<()> {
        Ok(())
    }
    /// When a step failed with `error`; the simulation holds the state before that step.
    fn failed(&mut self, _sim: &dyn DynSimulation, _error: &SolverError) {}
}

/// Largest number of output times a run may ask for.
pub(crate) const MAX_FRAMES: f64 = 1e5;

/// The output times `interval, 2 interval, …` below the final time `T`, then `T`, generated
/// one at a time.
#[derive(Clone, Copy, Debug)]
pub(crate) struct FrameTimes {
    interval: Option<f64>,
    t_end: f64,
}

impl FrameTimes {
    /// The schedule of `output.interval` up to `time.final`.
    ///
    /// # Errors
    /// An interval that is not finite and positive, or that asks for more than
    /// [`MAX_FRAMES`] output times.
    pub(crate) fn new(interval: Option<f64>, t_end: f64) -> Result<Self> {
        if let Some(dt) = interval {
            if !(dt.is_finite() && dt > 0.0) {
                bail!("key `output.interval`: {dt} is not a finite positive time");
            }
            if t_end / dt > MAX_FRAMES {
                bail!(
                    "key `output.interval`: {dt:e} up to time.final = {t_end} asks for {:.3e} \
                     output times, more than {MAX_FRAMES:e}",
                    t_end / dt
                );
            }
        }
        Ok(Self { interval, t_end })
    }

    /// The times, in increasing order, the last one `T`.
    pub(crate) fn iter(&self) -> impl Iterator<Item = f64> + '_ {
        let below = self.interval.into_iter().flat_map(move |dt| {
            (1usize..)
                .map(move |k| k as f64 * dt)
                .take_while(move |&t| t < self.t_end * (1.0 - 1e-12))
        });
        below.chain(std::iter::once(self.t_end))
    }
}

/// How a [`drive`] ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Ending {
    /// The final time was reached.
    Finished,
    /// The step limit was reached first.
    Interrupted,
}

/// Advances `sim` through the output times of `schedule` later than its current time, step by
/// step (the step sizes are those of one uninterrupted `advance_to` per output time), stopping
/// after `stop_after` steps in all if given, and tells the observers, in their order.
///
/// # Errors
/// An observer's error (the run stops there), or the solver's when a step fails (after every
/// observer has seen [`Observer::failed`]).
pub(crate) fn drive(
    sim: &mut dyn DynSimulation,
    schedule: &FrameTimes,
    stop_after: Option<usize>,
    restarted: bool,
    observers: &mut [&mut dyn Observer],
) -> Result<Ending, DriveError> {
    for o in observers.iter_mut() {
        o.start(sim, restarted)?;
    }
    let mut times = schedule.iter().enumerate().peekable();
    while let Some((k, t)) = times.next() {
        if t <= sim.time() {
            continue;
        }
        while sim.time() < t {
            if stop_after.is_some_and(|max| sim.steps() >= max) {
                for o in observers.iter_mut() {
                    o.interrupted(sim)?;
                }
                return Ok(Ending::Interrupted);
            }
            let before = sim.time();
            if let Err(e) = sim.advance_steps(t, 1, &mut |_| {}) {
                for o in observers.iter_mut() {
                    o.failed(sim, &e);
                }
                return Err(DriveError::Solver(e));
            }
            for o in observers.iter_mut() {
                o.step(sim, sim.time() - before)?;
            }
        }
        let last = times.peek().is_none();
        for o in observers.iter_mut() {
            o.frame(sim, k + 1, last)?;
        }
    }
    Ok(Ending::Finished)
}

/// Why [`drive`] stopped early.
#[derive(Debug)]
pub(crate) enum DriveError {
    /// A step failed.
    Solver(SolverError),
    /// An observer failed (e.g. a file could not be written).
    Observer(anyhow::Error),
}

impl From<anyhow::Error> for DriveError {
    fn from(e: anyhow::Error) -> Self {
        Self::Observer(e)
    }
}

/// The L2 error at the start and at every output time, `(t, error)`.
#[derive(Default)]
pub(crate) struct ErrorHistory(pub Vec<(f64, f64)>);

impl Observer for ErrorHistory {
    fn start(&mut self, sim: &dyn DynSimulation, _restarted: bool) -> Result<()> {
        self.0
            .extend(sim.diagnostics().l2_error.map(|e| (sim.time(), e)));
        Ok(())
    }
    fn frame(&mut self, sim: &dyn DynSimulation, _k: usize, _last: bool) -> Result<()> {
        self.0
            .extend(sim.diagnostics().l2_error.map(|e| (sim.time(), e)));
        Ok(())
    }
}

/// A progress bar on a terminal's standard error.
pub(crate) struct Progress {
    bar: indicatif::ProgressBar,
    t_end: f64,
}

impl Progress {
    /// A bar, when `show` is set and standard error is a terminal.
    pub(crate) fn new(show: bool, t_end: f64) -> Option<Self> {
        use std::io::IsTerminal;
        if !show || !std::io::stderr().is_terminal() {
            return None;
        }
        let bar = indicatif::ProgressBar::new(1000);
        let style =
            indicatif::ProgressStyle::with_template("{bar:40} {percent:>3}% {msg} ETA {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
        bar.set_style(style);
        Some(Self { bar, t_end })
    }
}

impl Observer for Progress {
    fn step(&mut self, sim: &dyn DynSimulation, _dt: f64) -> Result<()> {
        self.bar
            .set_position((1000.0 * sim.time() / self.t_end.max(f64::MIN_POSITIVE)) as u64);
        self.bar
            .set_message(format!("step {} t = {:.4e}", sim.steps(), sim.time()));
        Ok(())
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.bar.finish_and_clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_times_are_the_multiples_of_the_interval_then_the_final_time() {
        let times: Vec<f64> = FrameTimes::new(Some(0.25), 1.0).unwrap().iter().collect();
        assert_eq!(times, [0.25, 0.5, 0.75, 1.0]);
        // 0.3 does not divide 1: the last multiple below T, then T.
        let times: Vec<f64> = FrameTimes::new(Some(0.3), 1.0).unwrap().iter().collect();
        assert_eq!(times.len(), 4);
        assert_eq!(times[3], 1.0);
        // A multiple within 1e-12 of T is T itself (no near-duplicate frame).
        let times: Vec<f64> = FrameTimes::new(Some(0.1), 0.3).unwrap().iter().collect();
        assert_eq!(times.len(), 3, "{times:?}");
        let times: Vec<f64> = FrameTimes::new(None, 2.0).unwrap().iter().collect();
        assert_eq!(times, [2.0]);
    }

    #[test]
    fn a_schedule_of_too_many_frames_is_refused_before_any_is_made() {
        let e = FrameTimes::new(Some(1e-300), 1.0).unwrap_err().to_string();
        assert!(
            e.contains("output.interval") && e.contains("output times"),
            "{e}"
        );
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(FrameTimes::new(Some(bad), 1.0).is_err(), "{bad}");
        }
        assert!(FrameTimes::new(Some(1e-5), 1.0).is_ok());
    }
}
