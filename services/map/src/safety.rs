//! Global and local safety distances: reduce or increase by 10, 20, 50 or
//! 75 %, or restore the default; never below the minimum (seed 5.3.2).

/// Which safety distance a request changes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scope {
    Global,
    Local,
}

/// What a request does to it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Change {
    Reduce(u32),
    Increase(u32),
    Restore,
}

/// The percentages the seed allows.
pub const ALLOWED_PERCENTS: [u32; 4] = [10, 20, 50, 75];

/// The safety distances (metres) and their limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Safety {
    pub global_m: f64,
    pub local_m: f64,
    pub default_global_m: f64,
    pub default_local_m: f64,
    pub min_m: f64,
    pub robot_radius_m: f64,
}

/// A request the service refuses.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SafetyError {
    #[error("percent {0} is not one of 10, 20, 50, 75")]
    BadPercent(u32),
}

impl Safety {
    /// Defaults as configured; both distances start at their default.
    pub fn new(global_m: f64, local_m: f64, min_m: f64, robot_radius_m: f64) -> Self {
        Safety {
            global_m: global_m.max(min_m),
            local_m: local_m.max(min_m),
            default_global_m: global_m.max(min_m),
            default_local_m: local_m.max(min_m),
            min_m,
            robot_radius_m,
        }
    }

    /// Applies a change; returns whether the minimum clamped it.
    pub fn apply(&mut self, scope: Scope, change: Change) -> Result<bool, SafetyError> {
        let (value, default) = match scope {
            Scope::Global => (&mut self.global_m, self.default_global_m),
            Scope::Local => (&mut self.local_m, self.default_local_m),
        };
        let wanted = match change {
            Change::Reduce(p) | Change::Increase(p) if !ALLOWED_PERCENTS.contains(&p) => {
                return Err(SafetyError::BadPercent(p));
            }
            Change::Reduce(p) => *value * (1.0 - f64::from(p) / 100.0),
            Change::Increase(p) => *value * (1.0 + f64::from(p) / 100.0),
            Change::Restore => default,
        };
        let clamped = wanted < self.min_m;
        *value = wanted.max(self.min_m);
        Ok(clamped)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reduce_increase_restore_and_clamp() {
        let mut s = Safety::new(0.60, 0.60, 0.04, 0.20);
        assert_eq!(s.apply(Scope::Global, Change::Reduce(50)), Ok(false));
        assert!((s.global_m - 0.30).abs() < 1e-12);
        assert!((s.local_m - 0.60).abs() < 1e-12, "local untouched");
        assert_eq!(s.apply(Scope::Global, Change::Increase(20)), Ok(false));
        assert!((s.global_m - 0.36).abs() < 1e-12);
        for _ in 0..3 {
            s.apply(Scope::Global, Change::Reduce(75)).unwrap();
        }
        assert_eq!(s.global_m, 0.04);
        assert_eq!(s.apply(Scope::Global, Change::Reduce(10)), Ok(true));
        assert_eq!(
            s.apply(Scope::Local, Change::Reduce(30)),
            Err(SafetyError::BadPercent(30))
        );
        s.apply(Scope::Global, Change::Restore).unwrap();
        assert_eq!(s.global_m, 0.60);
    }
}
