//! Range beacons at known map points (UWB-like): each reading's likelihood
//! is a Gaussian about the particle's distance to the beacon with a uniform
//! floor for outliers, normalised so a perfect reading is 1.

use crate::params::Params;

/// One beacon range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeaconReading {
    /// The beacon's position in the map frame, metres.
    pub position: [f64; 2],
    /// Measured distance from the robot's centre to the beacon, metres.
    pub range_m: f64,
}

impl BeaconReading {
    /// True when every number is finite and the range non-negative and
    /// within `max_range_m`. Invalid readings are ignored.
    pub fn is_valid(&self, max_range_m: f64) -> bool {
        self.position[0].is_finite()
            && self.position[1].is_finite()
            && self.range_m.is_finite()
            && self.range_m >= 0.0
            && self.range_m <= max_range_m
    }
}

/// The beacon likelihood's numbers.
#[derive(Debug, Clone, Copy)]
pub(crate) struct BeaconModel {
    sigma: f64,
    z_rand: f64,
}

impl BeaconModel {
    pub fn new(params: &Params) -> Self {
        Self {
            sigma: params.sigma_beacon_m,
            z_rand: params.beacon_z_rand.max(1e-9),
        }
    }

    /// Likelihood of `reading` for a robot at (x, y), in (0, 1].
    #[inline]
    pub fn likelihood(&self, reading: &BeaconReading, x: f64, y: f64) -> f64 {
        let d = (reading.position[0] - x).hypot(reading.position[1] - y);
        let e = (reading.range_m - d) / self.sigma;
        (1.0 - self.z_rand) * (-0.5 * e * e).exp() + self.z_rand
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn peak_and_floor() {
        let m = BeaconModel::new(&Params::default());
        let r = BeaconReading {
            position: [3.0, 4.0],
            range_m: 5.0,
        };
        assert!((m.likelihood(&r, 0.0, 0.0) - 1.0).abs() < 1e-12);
        assert!(m.likelihood(&r, 3.0, 4.0) > 0.0);
        assert!(!BeaconReading {
            range_m: f64::NAN,
            ..r
        }
        .is_valid(15.0));
        assert!(!BeaconReading { range_m: 20.0, ..r }.is_valid(15.0));
    }
}
