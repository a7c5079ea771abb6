//! The particle filter: particles, the filter update (motion, weighing,
//! KLD-sampling resampling with augmented-MCL injection), the estimate (the
//! main cluster) and the modes (Tracking, Lost, Relocalizing).
//!
//! The particles stand at the odom pose `particles_odom`: [`Localizer::predict`]
//! moves them (with the motion model's noise) once the odometry has moved
//! `update_min_d_m` or turned `update_min_a_rad` from there, and marks a
//! sensor update due. Between, the estimate follows the odometry: the
//! cluster's pose composed with the odometry since `particles_odom`. While
//! tracking, a scan with no update due is still matched against the
//! estimate, so a robot kidnapped while standing still is noticed; while
//! relocalizing or lost, every scan updates (with roughening).

use crate::beacons::{BeaconModel, BeaconReading};
use crate::calib::Calibrator;
use crate::field::{DistanceField, MapGeometry};
use crate::motion::{gaussian, sample_motion, MotionNoise, Normal, OdomCalibration, OdomStep};
use crate::params::Params;
use crate::pose::{angle_diff, normalize_angle, Pose};
use crate::sensor::{self, Beam, BeamModel, PreparedBeam};
use crate::LocalizerError;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

/// What the filter believes about its pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Mode {
    /// The particles follow one pose, and the sensors agree with it.
    Tracking,
    /// No trustworthy pose: the filter searches the whole free space
    /// (global localization) on every scan. The mode at start, and after a
    /// relocalization that did not converge in `relocalize_timeout_s`.
    Lost,
    /// A global localization is converging, asked for by
    /// [`Localizer::init_global`] or started by the filter when tracking was
    /// lost.
    Relocalizing,
}

/// One pose hypothesis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Particle {
    /// The robot's map pose at the filter's odom pose.
    pub pose: Pose,
    /// Normalised weight (the particles' weights sum to 1).
    pub weight: f64,
    /// The particle's odometry calibration (its motion model re-integrates
    /// the wheel increments with it).
    pub calibration: OdomCalibration,
}

/// The filter's answer: the robot's map pose at the latest odom pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Weighted mean of the main cluster (yaw: circular mean).
    pub pose: Pose,
    /// Covariance of the main cluster, row-major over (x, y, yaw); m², m·rad,
    /// rad².
    pub covariance: [f64; 9],
    /// The filter's mode.
    pub mode: Mode,
}

/// What one sensor update did.
#[derive(Debug, Clone, PartialEq)]
pub struct UpdateReport {
    /// Mean per-reading likelihood at the estimate, in [0, 1] (1: every
    /// reading exactly as the map predicts). For ranges, over the
    /// informative beams (an echo, or one predicted by the map), skipped
    /// ones included; 1 when no beam is informative (nothing in range); 0
    /// when no reading was valid.
    pub match_score: f64,
    /// Readings used (beams, or beacon ranges).
    pub used_beams: u32,
    /// Beams left out as visitors (nearer than the map for most particles).
    pub skipped_beams: u32,
    /// A change of mode made by this update (or by `init_pose` /
    /// `init_global` since the last report), with a human reason.
    pub mode_changed: Option<(Mode, String)>,
}

impl UpdateReport {
    fn empty() -> Self {
        Self {
            match_score: 0.0,
            used_beams: 0,
            skipped_beams: 0,
            mode_changed: None,
        }
    }
}

/// Since when a sensor's match has been bad (for Lost) or good (for
/// converging), on the caller's clock.
#[derive(Debug, Clone, Copy, Default)]
struct Health {
    bad_since_s: Option<f64>,
    /// Scores below `lost_match` since `bad_since_s`: one scan alone (a quiet
    /// world sends no other) makes the robot lost only when it contradicts
    /// the map outright (below half of `lost_match`), not when it is merely
    /// poor (two echoes of three missed).
    bad_scans: u32,
    good_since_s: Option<f64>,
    /// The match score smoothed in time (exponential,
    /// `match_time_constant_s`)...
    smoothed: Option<f64>,
    /// ...of the latest score, held from its time (second field, advanced as
    /// it is integrated) until the next one: a sensor that sends only on
    /// change (the simulator's, while nothing moves) still says the same.
    /// `None` after a scan with too little to judge.
    held: Option<(f64, f64)>,
    /// The map-from-odom transform when the estimate began to look
    /// converged: convergence also asks that it stays (a cluster still
    /// drifting along a wall has not found its place).
    anchor: Option<Pose>,
}

impl Health {
    /// Integrates the held score up to `now_s`.
    fn advance(&mut self, now_s: f64, time_constant_s: f64) {
        let Some((raw, t)) = self.held else { return };
        if now_s <= t {
            return;
        }
        let a = if time_constant_s > 0.0 {
            1.0 - (-(now_s - t) / time_constant_s).exp()
        } else {
            1.0
        };
        self.smoothed = Some(self.smoothed.map_or(raw, |m| m + a * (raw - m)));
        self.held = Some((raw, now_s));
    }

    /// A new score at `now_s` (after [`Health::advance`] to then).
    fn hold(&mut self, score: f64, now_s: f64, time_constant_s: f64) {
        let t = self.held.map_or(now_s, |(_, t)| t.max(now_s));
        self.held = Some((score, t));
        if self.smoothed.is_none() || time_constant_s <= 0.0 {
            self.smoothed = Some(score);
        }
    }
}

/// The main cluster of the particles.
#[derive(Debug, Clone, Copy)]
struct Cluster {
    pose: Pose,
    covariance: [f64; 9],
    weight: f64,
}

/// The Monte-Carlo localizer. Deterministic for a given seed and input.
#[derive(Debug, Clone)]
pub struct Localizer {
    params: Params,
    field: DistanceField,
    free_cells: Vec<u32>,
    rng: ChaCha8Rng,
    particles: Vec<Particle>,
    /// The odom pose the particles stand at.
    particles_odom: Option<Pose>,
    latest_odom: Option<Pose>,
    due_ranges: bool,
    due_beacons: bool,
    mode: Mode,
    /// When the current search (Lost or Relocalizing) began; set by its
    /// first update.
    search_since_s: Option<f64>,
    cluster: Cluster,
    w_slow: f64,
    w_fast: f64,
    ranges_health: Health,
    beacons_health: Health,
    /// A change made by `init_pose` / `init_global`, for the next report.
    pending_change: Option<(Mode, String)>,
    /// Scans still to update with after converging, moving or not.
    settle_scans: usize,
    /// Scratch: expected ranges, particle-major.
    expected: Vec<f32>,
    /// Odometry self-calibration.
    calibrator: Calibrator,
}

/// Which sensor an update comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Sensor {
    Ranges,
    Beacons,
}

impl Localizer {
    /// A filter on `map`, particles spread over the free space (mode Lost
    /// until [`Localizer::init_pose`] or convergence). Fails on bad
    /// parameters, a bad map, or a map with no room for the robot.
    pub fn new(map: &MapGeometry, params: Params, seed: u64) -> Result<Self, LocalizerError> {
        params.validate()?;
        let (field, free_cells) = build_map(map, &params)?;
        let mut loc = Localizer {
            params,
            field,
            free_cells,
            rng: ChaCha8Rng::seed_from_u64(seed),
            particles: Vec::new(),
            particles_odom: None,
            latest_odom: None,
            due_ranges: false,
            due_beacons: false,
            mode: Mode::Lost,
            search_since_s: None,
            cluster: Cluster {
                pose: Pose::default(),
                covariance: [0.0; 9],
                weight: 0.0,
            },
            w_slow: 0.0,
            w_fast: 0.0,
            ranges_health: Health::default(),
            beacons_health: Health::default(),
            expected: Vec::new(),
            settle_scans: 0,
            pending_change: None,
            calibrator: Calibrator::default(),
        };
        loc.spread_global(Mode::Lost);
        Ok(loc)
    }

    /// Replaces the map (edited at run time); the particles are kept. On an
    /// error the old map stays.
    pub fn set_map(&mut self, map: &MapGeometry) -> Result<(), LocalizerError> {
        let (field, free_cells) = build_map(map, &self.params)?;
        self.field = field;
        self.free_cells = free_cells;
        Ok(())
    }

    /// The parameters in use.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The map model (occupancy grid and distance field).
    pub fn field(&self) -> &DistanceField {
        &self.field
    }

    /// The operator's "set pose": `init_particles` particles about `pose`
    /// (the robot's map pose at the latest odom pose), mode Tracking. A
    /// non-finite pose is ignored; a non-finite or negative spread counts as
    /// its absolute value or 0.
    pub fn init_pose(&mut self, pose: Pose, std_xy_m: f64, std_yaw_rad: f64) {
        if !pose.is_finite() {
            return;
        }
        let sane = |s: f64| if s.is_finite() { s.abs() } else { 0.0 };
        let (sxy, syaw) = (sane(std_xy_m), sane(std_yaw_rad));
        let n = self.params.init_particles;
        let w = 1.0 / n as f64;
        let cal = self.calibration_prior();
        let rng = &mut self.rng;
        self.particles = (0..n)
            .map(|_| Particle {
                pose: Pose {
                    x: pose.x + sxy * gaussian(rng),
                    y: pose.y + sxy * gaussian(rng),
                    yaw: normalize_angle(pose.yaw + syaw * gaussian(rng)),
                },
                weight: w,
                calibration: cal.sample(rng),
            })
            .collect();
        self.particles_odom = self.latest_odom;
        self.reset_search_state(Mode::Tracking);
        self.cluster = self.compute_cluster();
        self.pending_change = Some((
            Mode::Tracking,
            format!(
                "pose set to ({:.2}, {:.2}, {:.2})",
                pose.x, pose.y, pose.yaw
            ),
        ));
    }

    /// Global localization: `global_particles` particles uniform over the
    /// free space, yaw uniform; mode Relocalizing. The next update's report
    /// carries the change with `reason`.
    pub fn init_global(&mut self, reason: &str) {
        self.spread_global(Mode::Relocalizing);
        self.pending_change = Some((Mode::Relocalizing, format!("global localization: {reason}")));
    }

    /// Motion update from the latest odom pose to `odom` (the first call
    /// only stores it). Non-finite poses are ignored.
    pub fn predict(&mut self, odom: Pose) {
        if !odom.is_finite() {
            return;
        }
        self.latest_odom = Some(odom);
        let Some(from) = self.particles_odom else {
            self.particles_odom = Some(odom);
            return;
        };
        let moved = from.distance(&odom) >= self.params.update_min_d_m
            || angle_diff(odom.yaw, from.yaw).abs() >= self.params.update_min_a_rad;
        if moved {
            self.move_particles(odom);
            self.due_ranges = true;
            self.due_beacons = true;
        }
    }

    /// A scan of the range ring taken at odom pose `odom`, at `now_s` on the
    /// caller's clock. Invalid beams (non-finite, negative) are ignored.
    pub fn update_ranges(&mut self, odom: Pose, beams: &[Beam], now_s: f64) -> UpdateReport {
        self.predict(odom);
        let prepared = sensor::prepare(beams, &self.params);
        if prepared.is_empty() {
            return UpdateReport::empty();
        }
        let searching = self.mode != Mode::Tracking;
        let cast = self.params.ray_cast;
        let settling = self.settle_scans > 0;
        let skipped = if searching || self.due_ranges || settling {
            let skip = self.weigh_ranges(&prepared, searching);
            self.due_ranges = false;
            if !searching {
                self.settle_scans = self.settle_scans.saturating_sub(1);
            }
            Some(skip.iter().filter(|&&s| s).count())
        } else {
            None // No update due: the scan is only judged at the estimate.
        };
        // The match is judged at a tolerance of its own (at least
        // `match_sigma_m`), not at the weighting's sharpness: a sharper
        // `sigma_hit_m` must not make a well-placed robot look lost.
        let judge_scale = (self.params.match_sigma_m / self.params.sigma_hit_m).max(1.0);
        let model = BeamModel::new(&self.params, judge_scale);
        let est = self.estimate_pose();
        let matched = sensor::match_at(
            &self.field,
            cast,
            &model,
            &est,
            &prepared,
            self.params.skip_margin_m,
        );
        // An estimate where the robot cannot stand is no match at all.
        let matched = if self.collides(&est) {
            Some(sensor::Match {
                score: 0.0,
                judged: self.params.judge_min_beams.max(1),
                short: 0,
            })
        } else {
            matched
        };
        let skipped = skipped.unwrap_or(matched.map_or(0, |m| m.short)) as u32;
        let anchored = self.mode == Mode::Tracking
            && self.settle_scans == 0
            && self.cluster.covariance[8].max(0.0).sqrt() < self.params.odom_cal_sigma_rad
            && matched.is_some_and(|m| {
                m.judged >= self.params.judge_min_beams
                    && m.score >= self.params.good_match
                    && self
                        .ranges_health
                        .smoothed
                        .is_none_or(|m| m >= self.params.good_match)
            });
        self.calibrator
            .on_scan(anchored, self.cluster.pose.yaw, &self.params);
        let mode_changed = match matched {
            Some(m) if m.judged >= self.params.judge_min_beams => {
                self.judge(Sensor::Ranges, Some(m.score), now_s)
            }
            // (Almost) nothing within range but visitors: no evidence either way.
            _ => {
                self.ranges_health.held = None;
                None
            }
        };
        let score = matched.map(|m| m.score);
        // A change this update made supersedes one asked for before it.
        let mode_changed = mode_changed.or(self.pending_change.take());
        UpdateReport {
            match_score: score.unwrap_or(1.0),
            used_beams: prepared.len() as u32 - skipped,
            skipped_beams: skipped,
            mode_changed,
        }
    }

    /// Beacon ranges taken at odom pose `odom`, at `now_s`; fused as their
    /// own update. Invalid readings (non-finite, negative, beyond
    /// `beacon_max_range_m`) are ignored.
    pub fn update_beacons(
        &mut self,
        odom: Pose,
        readings: &[BeaconReading],
        now_s: f64,
    ) -> UpdateReport {
        self.predict(odom);
        let max = self.params.beacon_max_range_m;
        let valid: Vec<BeaconReading> = readings
            .iter()
            .copied()
            .filter(|r| r.is_valid(max))
            .collect();
        if valid.is_empty() {
            return UpdateReport::empty();
        }
        let model = BeaconModel::new(&self.params);
        let searching = self.mode != Mode::Tracking;
        if searching || self.due_beacons {
            self.prepare_search_update(searching);
            let mut log_l = Vec::with_capacity(self.particles.len());
            let collision = self.collision_log_l();
            for p in &self.particles {
                let ll: f64 = valid
                    .iter()
                    .map(|r| model.likelihood(r, p.pose.x, p.pose.y).ln())
                    .sum();
                log_l.push(ll + self.collision_penalty(&p.pose, collision));
            }
            self.apply_weights(&log_l, searching);
            self.due_beacons = false;
        }
        let est = self.estimate_pose();
        let score = if self.collides(&est) {
            0.0
        } else {
            valid
                .iter()
                .map(|r| model.likelihood(r, est.x, est.y))
                .sum::<f64>()
                / valid.len() as f64
        };
        let mut report = UpdateReport {
            match_score: score,
            used_beams: valid.len() as u32,
            skipped_beams: 0,
            mode_changed: None,
        };
        report.mode_changed = self
            .judge(Sensor::Beacons, Some(score), now_s)
            .or(self.pending_change.take());
        report
    }

    /// Judges the modes again at `now_s` on the latest scores, held since
    /// they came: a robot standing still in a quiet world gets a scan only
    /// when something changes, and a bad one must not wait for the next to
    /// count. Call it a few times a second; the changes as in
    /// [`UpdateReport::mode_changed`].
    pub fn tick(&mut self, now_s: f64) -> Option<(Mode, String)> {
        let ranges = self
            .ranges_health
            .held
            .and_then(|_| self.judge(Sensor::Ranges, None, now_s));
        let change = ranges.or_else(|| {
            self.beacons_health
                .held
                .and_then(|_| self.judge(Sensor::Beacons, None, now_s))
        });
        change.or(self.pending_change.take())
    }

    /// The robot's map pose at the latest odom pose, the main cluster's
    /// covariance, and the mode.
    pub fn estimate(&self) -> Estimate {
        Estimate {
            pose: self.estimate_pose(),
            covariance: self.cluster.covariance,
            mode: self.mode,
        }
    }

    /// The map-from-odom transform: the estimate composed with the inverse
    /// of the latest odom pose (identity-based when no odom came yet).
    pub fn map_from_odom(&self) -> Pose {
        let odom = self.latest_odom.unwrap_or_default();
        self.estimate_pose().compose(&odom.inverse())
    }

    /// The particles (poses at the filter's odom pose, normalised weights).
    pub fn particles(&self) -> &[Particle] {
        &self.particles
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The odometry self-calibration: the estimated wheel ratio and
    /// wheelbase corrections (E_d - 1, E_b - 1; plus the particles' weighted
    /// mean offsets, when they have their own), and the particles' weighted
    /// standard deviations about it.
    pub fn odom_calibration(&self) -> (OdomCalibration, OdomCalibration) {
        let (mut w, mut d, mut e, mut d2, mut e2) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for p in &self.particles {
            let c = p.calibration;
            w += p.weight;
            d += p.weight * c.wheel_ratio;
            e += p.weight * c.wheelbase;
            d2 += p.weight * c.wheel_ratio * c.wheel_ratio;
            e2 += p.weight * c.wheelbase * c.wheelbase;
        }
        let g = self.calibrator.estimate();
        if w <= 0.0 {
            return (g, OdomCalibration::default());
        }
        let (d, e) = (d / w, e / w);
        (
            OdomCalibration {
                wheel_ratio: g.wheel_ratio + d,
                wheelbase: g.wheelbase + e,
            },
            OdomCalibration {
                wheel_ratio: (d2 / w - d * d).max(0.0).sqrt(),
                wheelbase: (e2 / w - e * e).max(0.0).sqrt(),
            },
        )
    }

    // --- internals

    fn estimate_pose(&self) -> Pose {
        match (self.particles_odom, self.latest_odom) {
            (Some(from), Some(to)) => self.cluster.pose.compose(&from.between(&to)),
            _ => self.cluster.pose,
        }
    }

    /// What new particles draw their own calibration offset from.
    fn calibration_prior(&self) -> CalibrationPrior {
        let std = self.params.odom_cal_particle_std;
        CalibrationPrior {
            mean: OdomCalibration::default(),
            std: [std, std],
            max: self.params.odom_cal_max,
        }
    }

    /// The number of stretches of travel the calibration is made of.
    pub fn odom_calibration_stretches(&self) -> usize {
        self.calibrator.windows()
    }

    /// The log-likelihood factor of a particle standing inside an obstacle.
    fn collision_log_l(&self) -> f64 {
        self.params.collision_likelihood.max(1e-300).ln()
    }

    /// True when a robot at `pose` would overlap a wall or obstacle.
    fn collides(&self, pose: &Pose) -> bool {
        let clear = self.params.robot_radius_m - self.params.collision_margin_m;
        clear > 0.0 && self.field.distance(pose.x, pose.y) < clear
    }

    #[inline]
    fn collision_penalty(&self, pose: &Pose, log_l: f64) -> f64 {
        if self.collides(pose) {
            log_l
        } else {
            0.0
        }
    }

    fn reset_search_state(&mut self, mode: Mode) {
        self.calibrator.drop_anchor();
        self.mode = mode;
        self.settle_scans = 0;
        self.search_since_s = None;
        self.w_slow = 0.0;
        self.w_fast = 0.0;
        self.ranges_health = Health::default();
        self.beacons_health = Health::default();
        self.due_ranges = true;
        self.due_beacons = true;
    }

    fn spread_global(&mut self, mode: Mode) {
        self.spread_around(None, mode);
    }

    /// Particles over the free space, or over its part within `near.1` of `near.0`.
    fn spread_around(&mut self, near: Option<(Pose, f64)>, mode: Mode) {
        let n = self.params.global_particles;
        let w = 1.0 / n as f64;
        let cal = self.calibration_prior();
        self.particles = (0..n)
            .map(|_| Particle {
                pose: match near {
                    Some((center, radius)) => self.random_free_pose_near(&center, radius),
                    None => self.random_free_pose(),
                },
                weight: w,
                calibration: cal.sample(&mut self.rng),
            })
            .collect();
        self.particles_odom = self.latest_odom;
        self.reset_search_state(mode);
        self.cluster = self.compute_cluster();
    }

    /// `fraction` of `global_particles` drawn from the particles by weight
    /// (low-variance), with equal weights, as the spread ones get.
    fn draw_by_weight(&mut self, fraction: f64) -> Vec<Particle> {
        let n_all = self.params.global_particles;
        let n = ((fraction * n_all as f64).round() as usize).min(n_all);
        let w = 1.0 / n_all as f64;
        let u0 = self.rng.gen::<f64>();
        systematic(&self.particles, n, u0)
            .map(|i| Particle {
                weight: w,
                ..self.particles[i]
            })
            .collect()
    }

    /// A free pose within `radius` of `center` (rejection from the free cells;
    /// after 64 misses, wherever the last one fell).
    fn random_free_pose_near(&mut self, center: &Pose, radius: f64) -> Pose {
        let mut pose = self.random_free_pose();
        for _ in 0..64 {
            if (pose.x - center.x).hypot(pose.y - center.y) <= radius {
                break;
            }
            pose = self.random_free_pose();
        }
        pose
    }

    fn random_free_pose(&mut self) -> Pose {
        let cell = self.field.cell_m();
        // `build_map` refuses a map without free cells.
        let i = self.rng.gen_range(0..self.free_cells.len().max(1));
        let c = self
            .field
            .cell_center(self.free_cells.get(i).copied().unwrap_or(0));
        Pose {
            x: c[0] + (self.rng.gen::<f64>() - 0.5) * cell,
            y: c[1] + (self.rng.gen::<f64>() - 0.5) * cell,
            yaw: self.rng.gen_range(-PI..PI),
        }
    }

    fn move_particles(&mut self, to: Pose) {
        let Some(from) = self.particles_odom else {
            self.particles_odom = Some(to);
            return;
        };
        let step = OdomStep::between(&from, &to);
        let p = &self.params;
        let noise = MotionNoise {
            alpha1: p.alpha1,
            alpha2: p.alpha2,
            alpha3: p.alpha3,
            alpha4: p.alpha4,
        };
        let (walk, max, b) = (p.odom_cal_walk_std, p.odom_cal_max, p.wheelbase_m);
        self.calibrator.on_step(&step, p);
        let global = {
            let g = self.calibrator.estimate();
            let k = p.odom_cal_gain;
            OdomCalibration {
                wheel_ratio: k * g.wheel_ratio,
                wheelbase: k * g.wheelbase,
            }
        };
        let walk_d = walk * step.trans.abs().sqrt();
        let walk_e = walk * (step.rot1.abs() + step.rot2.abs()).sqrt();
        let mut normal = Normal::default();
        for particle in &mut self.particles {
            let cal = &mut particle.calibration;
            if walk > 0.0 {
                cal.wheel_ratio =
                    (cal.wheel_ratio + walk_d * normal.sample(&mut self.rng)).clamp(-max, max);
                cal.wheelbase =
                    (cal.wheelbase + walk_e * normal.sample(&mut self.rng)).clamp(-max, max);
            }
            let own = OdomCalibration {
                wheel_ratio: global.wheel_ratio + cal.wheel_ratio,
                wheelbase: global.wheelbase + cal.wheelbase,
            }
            .correct(&step, b);
            particle.pose = sample_motion(&particle.pose, &own, &noise, &mut self.rng);
        }
        // The cluster follows, so the next one can be looked for about it.
        self.cluster.pose = self.cluster.pose.compose(&from.between(&to));
        self.particles_odom = Some(to);
    }

    /// Before a searching update: bring the particles to the latest odom pose
    /// and roughen them.
    fn prepare_search_update(&mut self, searching: bool) {
        if !searching {
            return;
        }
        if let (Some(from), Some(to)) = (self.particles_odom, self.latest_odom) {
            if from != to {
                self.move_particles(to);
            }
        }
        let (sxy, syaw) = (self.params.roughen_xy_m, self.params.roughen_yaw_rad);
        let mut normal = Normal::default();
        for p in &mut self.particles {
            p.pose.x += sxy * normal.sample(&mut self.rng);
            p.pose.y += sxy * normal.sample(&mut self.rng);
            p.pose.yaw = normalize_angle(p.pose.yaw + syaw * normal.sample(&mut self.rng));
        }
    }

    /// The range update proper; returns the skip mask it used.
    fn weigh_ranges(&mut self, beams: &[PreparedBeam], searching: bool) -> Vec<bool> {
        self.prepare_search_update(searching);
        let nb = beams.len();
        let cast = self.params.ray_cast;
        self.expected.clear();
        self.expected.reserve(self.particles.len() * nb);
        let (mut rays, mut ranges) = (Vec::new(), Vec::new());
        for p in &self.particles {
            let (s, c) = p.pose.yaw.sin_cos();
            sensor::expected_ranges(
                &self.field,
                cast,
                (p.pose.x, p.pose.y, s, c),
                beams,
                &mut rays,
                &mut ranges,
                &mut self.expected,
            );
        }
        let skip = if searching {
            vec![false; nb]
        } else {
            let weights: Vec<f64> = self.particles.iter().map(|p| p.weight).collect();
            sensor::choose_skips(beams, &self.expected, &weights, &self.params)
        };
        let scale = if searching {
            // Annealing: a wider likelihood while the particles are spread.
            let cov = self.cluster.covariance;
            let spread = cov[0].max(cov[4]).max(0.0).sqrt();
            self.params.relocalize_sigma_scale * (spread / 0.1).clamp(1.0, 4.0)
        } else {
            1.0
        };
        let model = BeamModel::new(&self.params, scale);
        let exponent = if searching {
            self.params.relocalize_beam_exponent
        } else {
            self.params.beam_exponent
        };
        let collision = self.collision_log_l();
        let log_l: Vec<f64> = (0..self.particles.len())
            .map(|i| {
                let row = &self.expected[i * nb..(i + 1) * nb];
                // A product of likelihoods (each at least 1e-12) and one log,
                // folded into the log before it could underflow.
                let (mut prod, mut log_sum) = (1.0f64, 0.0f64);
                for ((b, &r), &s) in beams.iter().zip(row).zip(&skip) {
                    if s {
                        continue;
                    }
                    prod *= model.likelihood(b, r as f64);
                    if prod < 1e-200 {
                        log_sum += prod.ln();
                        prod = 1.0;
                    }
                }
                exponent * (log_sum + prod.ln())
                    + self.collision_penalty(&self.particles[i].pose, collision)
            })
            .collect();
        self.apply_weights(&log_l, searching);
        skip
    }

    /// Multiplies the weights by `exp(log_l)`, tracks the average likelihood
    /// (augmented MCL), resamples when due and recomputes the cluster.
    fn apply_weights(&mut self, log_l: &[f64], searching: bool) {
        let mut w_avg = 0.0;
        let mut best = f64::NEG_INFINITY;
        for (p, &l) in self.particles.iter().zip(log_l) {
            w_avg += p.weight * l.exp();
            best = best.max(p.weight.ln() + l);
        }
        if !best.is_finite() {
            return;
        }
        let mut total = 0.0;
        for (p, &l) in self.particles.iter_mut().zip(log_l) {
            p.weight = (p.weight.ln() + l - best).exp();
            total += p.weight;
        }
        for p in &mut self.particles {
            p.weight /= total;
        }
        let (a_slow, a_fast) = (self.params.alpha_slow, self.params.alpha_fast);
        if self.w_slow == 0.0 {
            self.w_slow = w_avg;
            self.w_fast = w_avg;
        } else {
            self.w_slow += a_slow * (w_avg - self.w_slow);
            self.w_fast += a_fast * (w_avg - self.w_fast);
        }
        let ess = 1.0
            / self
                .particles
                .iter()
                .map(|p| p.weight * p.weight)
                .sum::<f64>();
        if searching || ess < self.params.resample_ess_fraction * self.particles.len() as f64 {
            // The estimate is the weighted posterior's, before resampling
            // adds random particles.
            self.cluster = self.compute_cluster();
            self.resample(searching);
        } else {
            self.cluster = self.compute_cluster();
        }
    }

    /// KLD-sampling: the particle count for the number of histogram bins the
    /// posterior occupies (Fox 2003).
    fn kld_count(&self, searching: bool) -> usize {
        let p = &self.params;
        let n = self.particles.len();
        let floor = 0.1 / n as f64;
        let mut bins: Vec<(i64, i64, i64)> = self
            .particles
            .iter()
            .filter(|q| q.weight >= floor)
            .map(|q| {
                (
                    (q.pose.x / p.kld_bin_xy_m).floor() as i64,
                    (q.pose.y / p.kld_bin_xy_m).floor() as i64,
                    (q.pose.yaw / p.kld_bin_yaw_rad).floor() as i64,
                )
            })
            .collect();
        bins.sort_unstable();
        bins.dedup();
        let k = bins.len();
        let max = if searching {
            p.max_particles_global
        } else {
            p.max_particles
        };
        if k <= 1 {
            return p.min_particles;
        }
        let km1 = (k - 1) as f64;
        let a = 2.0 / (9.0 * km1);
        let n = km1 / (2.0 * p.kld_err) * (1.0 - a + a.sqrt() * p.kld_z).powi(3);
        (n.ceil() as usize).clamp(p.min_particles, max)
    }

    /// Low-variance (systematic) resampling to the KLD count, with a share of
    /// random free-space particles when the short-term likelihood has fallen
    /// below the long-term one (augmented MCL).
    fn resample(&mut self, searching: bool) {
        let target = self.kld_count(searching);
        let mut inject = if self.w_slow > 0.0 {
            (1.0 - self.w_fast / self.w_slow).clamp(0.0, self.params.max_inject_fraction)
        } else {
            0.0
        };
        if searching {
            inject = inject.max(self.params.search_inject_fraction);
        }
        let n_random = (inject * target as f64).round() as usize;
        let n_drawn = target - n_random.min(target);
        let mut out = Vec::with_capacity(target);
        let u0 = self.rng.gen::<f64>();
        out.extend(
            systematic(&self.particles, n_drawn, u0)
                .map(|i| (self.particles[i].pose, self.particles[i].calibration)),
        );
        // While searching, every other random particle is drawn about the
        // main cluster instead (a local search: the particles only diffuse
        // by roughening, too slowly to cross a few decimetres).
        let centre = self.cluster.pose;
        let (lxy, lyaw) = (
            self.params.local_inject_xy_m,
            self.params.local_inject_yaw_rad,
        );
        let mut normal = Normal::default();
        let mut local = false;
        let cal = self.calibration_prior();
        while out.len() < target {
            // While tracking, every one: the estimate may not jump to a
            // random place that happens to fit a sparse scan (a lost robot is
            // found by the match score and searched for globally).
            local = !searching || !local;
            let p = if local {
                Pose {
                    x: centre.x + lxy * normal.sample(&mut self.rng),
                    y: centre.y + lxy * normal.sample(&mut self.rng),
                    yaw: normalize_angle(centre.yaw + lyaw * normal.sample(&mut self.rng)),
                }
            } else {
                self.random_free_pose()
            };
            out.push((p, cal.sample(&mut self.rng)));
        }
        let w = 1.0 / out.len() as f64;
        self.particles = out
            .into_iter()
            .map(|(pose, calibration)| Particle {
                pose,
                weight: w,
                calibration,
            })
            .collect();
    }

    /// The main cluster: the heaviest cell of a coarse histogram, refined to
    /// the particles within `cluster_radius_m` of its weighted mean.
    fn compute_cluster(&self) -> Cluster {
        let r = self.params.cluster_radius_m;
        let cell_of = |p: &Particle| ((p.pose.x / r).floor() as i64, (p.pose.y / r).floor() as i64);
        let mut cells: Vec<((i64, i64), f64)> = self
            .particles
            .iter()
            .map(|p| (cell_of(p), p.weight))
            .collect();
        cells.sort_unstable_by_key(|c| c.0);
        // The heaviest cell (the first of equals, in key order).
        let mut heaviest: Option<((i64, i64), f64)> = None;
        let mut i = 0;
        while i < cells.len() {
            let key = cells[i].0;
            let mut w = 0.0;
            while i < cells.len() && cells[i].0 == key {
                w += cells[i].1;
                i += 1;
            }
            if heaviest.is_none_or(|(_, best)| w > best) {
                heaviest = Some((key, w));
            }
        }
        let Some(((cx, cy), _)) = heaviest else {
            return self.cluster;
        };
        // While tracking, the cluster stays where it was as long as it holds
        // `cluster_keep_weight` of the particles: a mode elsewhere that fits
        // a sparse scan as well must not make the estimate jump (a wrong
        // pose is found by the match score, and searched for globally).
        let previous = (self.mode == Mode::Tracking && self.cluster.weight > 0.0)
            .then(|| {
                let prev = self.cluster.pose;
                weighted_mean(self.particles.iter().filter(|p| within(&p.pose, &prev, r)))
            })
            .flatten()
            .filter(|(_, w)| *w >= self.params.cluster_keep_weight);
        // Otherwise start from the 3 x 3 cells about the heaviest one; then
        // twice recentre on the particles within the radius.
        let mut centre = match previous {
            Some((pose, _)) => pose,
            None => weighted_mean(self.particles.iter().filter(|p| {
                ((p.pose.x / r).floor() as i64 - cx).abs() <= 1
                    && ((p.pose.y / r).floor() as i64 - cy).abs() <= 1
            }))
            .map(|(pose, _)| pose)
            .unwrap_or_default(),
        };
        let mut weight = 0.0;
        for _ in 0..2 {
            let near = self
                .particles
                .iter()
                .filter(|p| within(&p.pose, &centre, r));
            if let Some((pose, w)) = weighted_mean(near) {
                centre = pose;
                weight = w;
            }
        }
        let mut cov = [0.0; 9];
        if weight > 0.0 {
            for p in self
                .particles
                .iter()
                .filter(|p| within(&p.pose, &centre, r))
            {
                let d = [
                    p.pose.x - centre.x,
                    p.pose.y - centre.y,
                    angle_diff(p.pose.yaw, centre.yaw),
                ];
                for i in 0..3 {
                    for j in 0..3 {
                        cov[i * 3 + j] += p.weight * d[i] * d[j];
                    }
                }
            }
            for c in &mut cov {
                *c /= weight;
            }
        }
        Cluster {
            pose: centre,
            covariance: cov,
            weight,
        }
    }

    /// Mode changes after an update whose match score at the estimate was
    /// `score`.
    fn judge(&mut self, sensor: Sensor, score: Option<f64>, now_s: f64) -> Option<(Mode, String)> {
        if !now_s.is_finite() {
            return None;
        }
        let p = self.params.clone();
        let cov = self.cluster.covariance;
        let (std_x, std_y, std_yaw) = (
            cov[0].max(0.0).sqrt(),
            cov[4].max(0.0).sqrt(),
            cov[8].max(0.0).sqrt(),
        );
        let est = self.estimate_pose();
        let odom = self.latest_odom.unwrap_or_default();
        let health = match sensor {
            Sensor::Ranges => &mut self.ranges_health,
            Sensor::Beacons => &mut self.beacons_health,
        };
        health.advance(now_s, p.match_time_constant_s);
        let new_score = score;
        if let Some(score) = score {
            health.hold(score, now_s, p.match_time_constant_s);
        }
        let score = health.smoothed?;
        let since = |slot: &mut Option<f64>| -> f64 {
            let t0 = match *slot {
                Some(t) if t <= now_s => t,
                _ => {
                    *slot = Some(now_s);
                    now_s
                }
            };
            now_s - t0
        };
        match self.mode {
            Mode::Tracking => {
                let reason = if score < p.lost_match {
                    let bad_s = since(&mut health.bad_since_s);
                    if new_score.is_some_and(|s| s < p.lost_match) {
                        health.bad_scans += 1;
                    }
                    let outright = health.held.is_some_and(|(raw, _)| raw < 0.5 * p.lost_match);
                    let evidence = health.bad_scans >= 2 || outright;
                    (bad_s >= p.lost_after_s && evidence).then(|| {
                        format!(
                            "match {score:.2} below {:.2} for {bad_s:.1} s",
                            p.lost_match
                        )
                    })
                } else {
                    health.bad_since_s = None;
                    health.bad_scans = 0;
                    None
                };
                let reason = reason.or_else(|| {
                    (std_x.max(std_y) > p.lost_std_xy_m).then(|| {
                        format!(
                            "estimate spread {:.2} m above {:.2} m",
                            std_x.max(std_y),
                            p.lost_std_xy_m
                        )
                    })
                });
                let reason = reason?;
                let radius = p.relocalize_radius_m;
                let (near, where_) = if radius > 0.0 {
                    (
                        Some((est, radius)),
                        format!("within {radius:.0} m of the last pose"),
                    )
                } else {
                    (None, "over the whole floor".to_string())
                };
                let kept = self.draw_by_weight(p.relocalize_keep_fraction);
                self.spread_around(near, Mode::Relocalizing);
                let n = kept.len().min(self.particles.len());
                self.particles[..n].copy_from_slice(&kept[..n]);
                self.cluster = self.compute_cluster();
                self.search_since_s = Some(now_s);
                Some((
                    Mode::Relocalizing,
                    format!("lost tracking ({reason}); relocalizing {where_}"),
                ))
            }
            Mode::Lost | Mode::Relocalizing => {
                let converged = self.cluster.weight >= p.converged_cluster_weight
                    && std_x.max(std_y) < p.converged_std_xy_m
                    && std_yaw < p.converged_std_yaw_rad
                    && score >= p.good_match;
                let drifted = health
                    .anchor
                    .is_some_and(|a| a.compose(&odom).distance(&est) > 0.5 * p.converged_std_xy_m);
                if converged && !drifted {
                    health.anchor.get_or_insert(est.compose(&odom.inverse()));
                    let good_s = since(&mut health.good_since_s);
                    if good_s >= p.converge_after_s {
                        self.reset_search_state(Mode::Tracking);
                        self.settle_scans = p.settle_scans;
                        return Some((
                            Mode::Tracking,
                            format!(
                                "converged: std x {std_x:.2} m, y {std_y:.2} m, yaw {std_yaw:.2} rad, match {score:.2} for {good_s:.1} s"
                            ),
                        ));
                    }
                } else {
                    health.good_since_s = None;
                    health.anchor = None;
                }
                let searched_s = since(&mut self.search_since_s);
                if searched_s >= p.relocalize_timeout_s {
                    self.spread_global(Mode::Lost);
                    self.search_since_s = Some(now_s);
                    return Some((
                        Mode::Lost,
                        format!(
                            "no convergence in {searched_s:.0} s; global localization restarted"
                        ),
                    ));
                }
                None
            }
        }
    }
}

/// A normal distribution of calibrations.
#[derive(Debug, Clone, Copy)]
struct CalibrationPrior {
    mean: OdomCalibration,
    std: [f64; 2],
    max: f64,
}

impl CalibrationPrior {
    fn sample<R: Rng>(&self, rng: &mut R) -> OdomCalibration {
        OdomCalibration {
            wheel_ratio: (self.mean.wheel_ratio + self.std[0] * gaussian(rng))
                .clamp(-self.max, self.max),
            wheelbase: (self.mean.wheelbase + self.std[1] * gaussian(rng))
                .clamp(-self.max, self.max),
        }
    }
}

/// Low-variance (systematic) resampling: the indices of `n` draws from the
/// particles by weight, the comb offset by `u0` (uniform in [0, 1)) of a
/// step. None from no particles.
fn systematic(particles: &[Particle], n: usize, u0: f64) -> impl Iterator<Item = usize> + '_ {
    let step = 1.0 / n.max(1) as f64;
    let mut u = u0 * step;
    let (mut i, mut cum) = (0, particles.first().map_or(0.0, |p| p.weight));
    (0..if particles.is_empty() { 0 } else { n }).map(move |_| {
        while u > cum && i + 1 < particles.len() {
            i += 1;
            cum += particles[i].weight;
        }
        u += step;
        i
    })
}

/// True when `a` is within `r` of `b` (positions).
#[inline]
fn within(a: &Pose, b: &Pose, r: f64) -> bool {
    let (dx, dy) = (a.x - b.x, a.y - b.y);
    dx * dx + dy * dy <= r * r
}

/// Weighted mean pose (circular mean in yaw) and total weight of some
/// particles; `None` when they weigh nothing.
fn weighted_mean<'a>(particles: impl Iterator<Item = &'a Particle>) -> Option<(Pose, f64)> {
    let (mut w, mut x, mut y, mut s, mut c) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for p in particles {
        w += p.weight;
        x += p.weight * p.pose.x;
        y += p.weight * p.pose.y;
        s += p.weight * p.pose.yaw.sin();
        c += p.weight * p.pose.yaw.cos();
    }
    (w > 0.0).then(|| {
        (
            Pose {
                x: x / w,
                y: y / w,
                yaw: s.atan2(c),
            },
            w,
        )
    })
}

fn build_map(
    map: &MapGeometry,
    params: &Params,
) -> Result<(DistanceField, Vec<u32>), LocalizerError> {
    let field = DistanceField::build(map, params.cell_m)?;
    let free = field.free_cells(params.robot_radius_m);
    if free.is_empty() {
        return Err(LocalizerError::NoFreeSpace {
            radius_m: params.robot_radius_m,
        });
    }
    Ok((field, free))
}
