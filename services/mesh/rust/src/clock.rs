//! The mesh clock: wall time, or the simulator's clock followed from `clock`.
//!
//! Between clock messages sim time is extrapolated at the published rate, so
//! a sleep is one condition wait, woken early by each clock message.

use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

#[derive(Debug)]
struct State {
    base_sim_s: f64,
    base_wall: Instant,
    rate: f64,
    started: bool,
}

/// Seconds on the mesh clock (sim seconds in sim mode, epoch seconds otherwise).
#[derive(Debug)]
pub struct Clock {
    sim: bool,
    state: Mutex<State>,
    changed: Condvar,
}

impl Clock {
    pub fn new(sim: bool) -> Self {
        Clock {
            sim,
            state: Mutex::new(State {
                base_sim_s: 0.0,
                base_wall: Instant::now(),
                rate: if sim { 0.0 } else { 1.0 },
                started: !sim,
            }),
            changed: Condvar::new(),
        }
    }

    pub fn is_sim(&self) -> bool {
        self.sim
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        // A poisoned lock only means a panicking reader; the state stays valid.
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn sim_now(s: &State) -> f64 {
        s.base_sim_s + s.base_wall.elapsed().as_secs_f64() * s.rate
    }

    /// Current mesh time in seconds.
    pub fn now_s(&self) -> f64 {
        if !self.sim {
            return SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map(|d| d.as_secs_f64())
                .unwrap_or(0.0);
        }
        Self::sim_now(&self.lock())
    }

    /// Take a clock message.
    pub fn update(&self, sim_time_s: f64, rate: f64, paused: bool) {
        let mut s = self.lock();
        s.base_sim_s = sim_time_s;
        s.base_wall = Instant::now();
        s.rate = if paused { 0.0 } else { rate.max(0.0) };
        s.started = true;
        self.changed.notify_all();
    }

    /// The wall duration `dt` of mesh time lasts now (`None`: paused, unbounded).
    pub fn wall_timeout(&self, dt: Duration) -> Option<Duration> {
        if !self.sim {
            return Some(dt);
        }
        let rate = self.lock().rate;
        (rate > 0.0).then(|| dt.div_f64(rate))
    }

    /// Sleep `dt` of mesh time.
    pub fn sleep(&self, dt: Duration) {
        if !self.sim {
            std::thread::sleep(dt);
            return;
        }
        let mut s = self.lock();
        let target = Self::sim_now(&s) + dt.as_secs_f64();
        loop {
            let remaining = target - Self::sim_now(&s);
            if remaining <= 0.0 {
                return;
            }
            s = if s.rate > 0.0 {
                let wall = Duration::from_secs_f64(remaining / s.rate);
                self.changed
                    .wait_timeout(s, wall)
                    .unwrap_or_else(|e| e.into_inner())
                    .0
            } else {
                self.changed.wait(s).unwrap_or_else(|e| e.into_inner())
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sim_clock_extrapolates_and_pauses() {
        let c = Clock::new(true);
        assert_eq!(c.now_s(), 0.0);
        c.update(10.0, 0.0, true);
        assert_eq!(c.now_s(), 10.0);
        assert_eq!(c.wall_timeout(Duration::from_secs(1)), None);
        c.update(10.0, 100.0, false);
        c.sleep(Duration::from_secs(2)); // 20 ms of wall time at 100x
        assert!(c.now_s() >= 12.0);
        assert_eq!(
            c.wall_timeout(Duration::from_secs(1)),
            Some(Duration::from_millis(10))
        );
    }
}
