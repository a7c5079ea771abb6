//! Odometry self-calibration: an online estimate of the systematic errors of
//! the differential drive (UMBmark's wheel-diameter ratio E_d and wheelbase
//! error E_b), from how the filter's heading, anchored by the range sensors,
//! turns against the odometry's.
//!
//! The odometry integrates its wheel increments with nominal diameters and
//! the nominal wheelbase `b`. Over a stretch of travel where the odometry
//! drove `A = Σ trans / b` (wheelbase lengths) and turned `B = Σ dyaw`, the
//! true heading change is `(B + d A) / (1 + e)`, to first order
//! `B + d A - e B`, with `d = E_d - 1`, `e = E_b - 1`. Each stretch between
//! two moments when the estimate is anchored by the sensors (tracking, a
//! good match over enough beams for several scans) is one linear
//! observation `Δyaw_estimate - B = d A - e B` of the two factors, weighed
//! by `1 / odom_cal_sigma_rad²`; the factors are the regularised least
//! squares solution (a normal prior of `odom_cal_prior_std` about 0).
//! Stretches with little travel and turning say little (small `A`, `B`) and
//! count little by themselves; the anchor is dropped when the filter leaves
//! Tracking, so a kidnap or a relocalization is not taken for a heading
//! error.

use crate::motion::{OdomCalibration, OdomStep};
use crate::params::Params;
use crate::pose::angle_diff;

/// The estimator's state.
#[derive(Debug, Clone, Default)]
pub(crate) struct Calibrator {
    /// Normal equations: information matrix (symmetric, row-major 2 x 2)...
    info: [f64; 4],
    /// ...and information vector.
    vec: [f64; 2],
    /// Heading of the estimate at the start of the current stretch.
    anchor_yaw: Option<f64>,
    /// Odometry since the anchor: travel in wheelbases, and turning.
    a: f64,
    b: f64,
    /// Consecutive anchored scans.
    good_scans: usize,
    /// Stretches used.
    windows: usize,
    estimate: OdomCalibration,
}

impl Calibrator {
    /// The current estimate.
    pub fn estimate(&self) -> OdomCalibration {
        self.estimate
    }

    /// Stretches of travel the estimate is made of.
    pub fn windows(&self) -> usize {
        self.windows
    }

    /// The odometry moved the particles by `step` (raw odometry).
    pub fn on_step(&mut self, step: &OdomStep, params: &Params) {
        if self.anchor_yaw.is_some() {
            self.a += step.trans / params.wheelbase_m;
            self.b += step.rot1 + step.rot2;
        }
    }

    /// The filter lost its anchor (left Tracking, a new pose was set).
    pub fn drop_anchor(&mut self) {
        self.anchor_yaw = None;
        self.good_scans = 0;
        self.a = 0.0;
        self.b = 0.0;
    }

    /// After a scan: `anchored` when the estimate is held by the sensors
    /// (tracking, good match over enough beams, little yaw spread); `yaw` the
    /// estimate's heading
    /// at the particles' odom pose.
    pub fn on_scan(&mut self, anchored: bool, yaw: f64, params: &Params) {
        if params.odom_cal_prior_std <= 0.0 {
            return;
        }
        if !anchored {
            self.good_scans = 0;
            return;
        }
        self.good_scans += 1;
        if self.good_scans < params.odom_cal_anchor_scans {
            return;
        }
        let Some(y0) = self.anchor_yaw else {
            self.anchor_yaw = Some(yaw);
            self.a = 0.0;
            self.b = 0.0;
            return;
        };
        if self.a.abs() * params.wheelbase_m < params.odom_cal_window_m && self.b.abs() < 1.0 {
            return;
        }
        // Unwrapped: the estimate's heading change is the odometry's plus a
        // small residual.
        let y = angle_diff(yaw - y0, self.b);
        let x = [self.a, -self.b];
        let sigma = params.odom_cal_sigma_rad;
        // Huber: a stretch far off the current estimate (a wrong anchor)
        // counts as one at two standard deviations.
        let r = (y - x[0] * self.estimate.wheel_ratio - x[1] * self.estimate.wheelbase) / sigma;
        let w = (2.0 / r.abs()).min(1.0) / (sigma * sigma);
        let keep = params.odom_cal_forget;
        for i in 0..2 {
            for j in 0..2 {
                self.info[i * 2 + j] = keep * self.info[i * 2 + j] + w * x[i] * x[j];
            }
            self.vec[i] = keep * self.vec[i] + w * x[i] * y;
        }
        self.windows += 1;
        let prior = 1.0 / (params.odom_cal_prior_std * params.odom_cal_prior_std);
        let (m00, m01, m11) = (self.info[0] + prior, self.info[1], self.info[3] + prior);
        let det = m00 * m11 - m01 * m01;
        if det > 0.0 {
            let max = params.odom_cal_max;
            let d = (m11 * self.vec[0] - m01 * self.vec[1]) / det;
            let e = (m00 * self.vec[1] - m01 * self.vec[0]) / det;
            self.estimate = OdomCalibration {
                wheel_ratio: d.clamp(-max, max),
                wheelbase: e.clamp(-max, max),
            };
        }
        self.anchor_yaw = Some(yaw);
        self.a = 0.0;
        self.b = 0.0;
    }
}
