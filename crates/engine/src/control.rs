//! Stopping a long computation from outside: a deadline, and a callback that the engine
//! polls every few milliseconds of work (the Python binding's runs the interpreter's
//! signal handlers, so Ctrl-C interrupts a call).

use std::time::{Duration, Instant};

/// Why a computation stopped early.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stop {
    /// The callback asked to stop.
    Cancelled,
    /// The deadline passed; the limit that was given, in seconds.
    TimedOut { seconds: f64 },
}

/// A deadline and a cancel callback; `Control::none()` never stops anything.
#[derive(Clone, Copy, Default)]
pub struct Control<'c> {
    deadline: Option<(Instant, Duration)>,
    cancel: Option<&'c dyn Fn() -> bool>,
}

impl std::fmt::Debug for Control<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Control")
            .field("deadline", &self.deadline)
            .field("cancel", &self.cancel.is_some())
            .finish()
    }
}

/// Units of work (insertions, refinement steps) between two polls: a few milliseconds.
pub const POLL_EVERY: u32 = 4096;

impl<'c> Control<'c> {
    pub fn none() -> Self {
        Control::default()
    }

    /// Stops once `limit` has passed from now.
    pub fn with_timeout(mut self, limit: Option<Duration>) -> Self {
        self.deadline = limit.map(|d| (Instant::now() + d, d));
        self
    }

    /// Stops when `cancel` returns true (it is called on the calling thread only).
    pub fn with_cancel(mut self, cancel: &'c dyn Fn() -> bool) -> Self {
        self.cancel = Some(cancel);
        self
    }

    /// Whether to stop now.
    pub fn check(&self) -> Result<(), Stop> {
        if let Some(cancel) = self.cancel {
            if cancel() {
                return Err(Stop::Cancelled);
            }
        }
        match self.deadline {
            Some((at, limit)) if Instant::now() >= at => Err(Stop::TimedOut {
                seconds: limit.as_secs_f64(),
            }),
            _ => Ok(()),
        }
    }
}

/// Counts units of work and polls `control` every `POLL_EVERY` of them.
#[derive(Debug, Default)]
pub struct Poll {
    count: u32,
}

impl Poll {
    #[inline]
    pub fn tick(&mut self, control: &Control) -> Result<(), Stop> {
        self.count += 1;
        if self.count >= POLL_EVERY {
            self.count = 0;
            control.check()
        } else {
            Ok(())
        }
    }
}

#[cfg(test)]
mod test {
    use super::*;
    use std::cell::Cell;

    #[test]
    fn none_never_stops() {
        let mut poll = Poll::default();
        for _ in 0..3 * POLL_EVERY {
            assert!(poll.tick(&Control::none()).is_ok());
        }
    }

    #[test]
    fn cancel_is_polled_every_few_thousand_ticks() {
        let calls = Cell::new(0u32);
        let cancel = || {
            calls.set(calls.get() + 1);
            calls.get() >= 2
        };
        let control = Control::none().with_cancel(&cancel);
        let mut poll = Poll::default();
        let mut ticks = 0;
        while poll.tick(&control).is_ok() {
            ticks += 1;
        }
        assert_eq!(calls.get(), 2);
        assert_eq!(ticks, 2 * POLL_EVERY - 1);
    }

    #[test]
    fn deadline_in_the_past_stops_with_its_limit() {
        let control = Control::none().with_timeout(Some(Duration::ZERO));
        assert_eq!(control.check(), Err(Stop::TimedOut { seconds: 0.0 }));
    }
}
