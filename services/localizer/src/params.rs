//! Every number of the filter, with defaults close to AMCL's for a small
//! differential-drive robot with a ring of sonar and infrared sensors.

use crate::LocalizerError;

/// The most particles any count may ask for.
pub const MAX_PARTICLES: usize = 1_000_000;

/// How expected ranges are ray-cast.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RayCast {
    /// Sphere tracing on the distance field (the filter's own).
    #[default]
    SphereTrace,
    /// Fixed-step marching on the occupancy grid, one cell a step: the
    /// benchmark's baseline, same results, slower.
    GridMarch,
}

/// The filter's parameters. Units are in the names (SI). [`Params::validate`]
/// refuses non-finite, negative or inconsistent values.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    // --- map model
    /// Cell of the occupancy grid and distance field, metres.
    pub cell_m: f64,
    /// Robot radius: global samples keep this clearance from obstacles.
    pub robot_radius_m: f64,
    /// A particle whose centre is nearer than `robot_radius_m` less this to
    /// a wall or obstacle stands where the robot cannot: ...
    pub collision_margin_m: f64,
    /// ...its weight is multiplied by this at every update, and an estimate
    /// there counts as a match of 0 (lost).
    pub collision_likelihood: f64,

    // --- particles and resampling
    /// Fewest particles KLD-sampling keeps.
    pub min_particles: usize,
    /// Most particles KLD-sampling keeps while tracking.
    pub max_particles: usize,
    /// Particles spread over the free space by a global initialization.
    pub global_particles: usize,
    /// Most particles KLD-sampling keeps while relocalizing or lost.
    pub max_particles_global: usize,
    /// Particles drawn around the pose by [`crate::Localizer::init_pose`].
    pub init_particles: usize,
    /// KLD-sampling: bound on the error between sampled and true posterior.
    pub kld_err: f64,
    /// KLD-sampling: upper standard normal quantile of the bound's confidence
    /// (2.326 for 0.99).
    pub kld_z: f64,
    /// KLD-sampling histogram bin in x and y, metres.
    pub kld_bin_xy_m: f64,
    /// KLD-sampling histogram bin in yaw, radians.
    pub kld_bin_yaw_rad: f64,
    /// Resample when the effective sample size falls below this fraction of
    /// the particle count (always while relocalizing or lost).
    pub resample_ess_fraction: f64,

    // --- motion model (AMCL's "diff" odometry model; variances)
    /// Rotation noise from rotation.
    pub alpha1: f64,
    /// Rotation noise from translation, rad² per m².
    pub alpha2: f64,
    /// Translation noise from translation.
    pub alpha3: f64,
    /// Translation noise from rotation, m² per rad².
    pub alpha4: f64,
    /// Filter update after this much travel since the last one, metres.
    pub update_min_d_m: f64,
    /// Filter update after this much turning since the last one, radians.
    pub update_min_a_rad: f64,
    /// Nominal wheelbase of the odometry, metres: the wheel increments are
    /// recovered from an odometry step with it, for the self-calibration.
    pub wheelbase_m: f64,
    /// Odometry self-calibration ([`crate::OdomCalibration`]): standard
    /// deviation of the prior (about 0) of the wheel-ratio and wheelbase
    /// corrections the filter estimates from its anchored heading against
    /// the odometry's (0: no calibration).
    pub odom_cal_prior_std: f64,
    /// Standard deviation of the heading change of the estimate between two
    /// anchored moments, radians: the weight of one stretch.
    pub odom_cal_sigma_rad: f64,
    /// A stretch is closed after at least this much travel (or a radian of
    /// turning), metres.
    pub odom_cal_window_m: f64,
    /// The estimate is anchored after this many consecutive scans while
    /// tracking with at least `judge_min_beams` beams and a smoothed match
    /// of `good_match`.
    pub odom_cal_anchor_scans: usize,
    /// The fraction of the estimated calibration the motion model applies
    /// (0: estimated and reported only; 1: all of it).
    pub odom_cal_gain: f64,
    /// Forgetting factor of the calibration per stretch (1: none).
    pub odom_cal_forget: f64,
    /// The corrections are held within plus or minus this.
    pub odom_cal_max: f64,
    /// Each particle's own offset from the estimated calibration: drawn
    /// from a normal of this standard deviation (0: none)...
    pub odom_cal_particle_std: f64,
    /// ...and random-walked by this per sqrt(metre) of travel (the wheel
    /// ratio) and per sqrt(radian) of turning (the wheelbase).
    pub odom_cal_walk_std: f64,
    /// Roughening jitter (standard deviation) added to every particle at
    /// each update while relocalizing or lost, metres.
    pub roughen_xy_m: f64,
    /// The same in yaw, radians.
    pub roughen_yaw_rad: f64,

    // --- range sensor beam model
    /// Standard deviation of a hit about the expected range, metres.
    pub sigma_hit_m: f64,
    /// The match score (modes, lost detection) is computed with a hit
    /// standard deviation of at least this, metres.
    pub match_sigma_m: f64,
    /// Weight of the Gaussian hit term.
    pub z_hit: f64,
    /// Weight of the short-reading (exponential) term: visitors.
    pub z_short: f64,
    /// Weight of the uniform random term.
    pub z_rand: f64,
    /// Rate of the short-reading exponential, 1/m.
    pub lambda_short: f64,
    /// Likelihood (relative to a perfect match) of "no echo" where the map
    /// predicts one: the sensors miss about this fraction of echoes.
    pub miss_likelihood: f64,
    /// Tempering: each beam's log-likelihood is multiplied by this before
    /// summing, so the ring of correlated beams does not make the weights
    /// over-confident (1/16 is a geometric mean, 1 the raw product).
    pub beam_exponent: f64,
    /// The tempering exponent while relocalizing or lost, lower: a robot
    /// standing still sees the same scene scan after scan, and treating each
    /// as new evidence would collapse the particles on the first plausible
    /// place before the right one is found.
    pub relocalize_beam_exponent: f64,
    /// Cone width of the wide (ultrasonic) beams, radians.
    pub cone_width_rad: f64,
    /// Beams whose `max_range_m` is at least this are wide cones (their echo
    /// is the nearest thing in the cone); shorter ones are single rays.
    pub cone_min_max_range_m: f64,
    /// Rays cast across a cone (its edges and evenly between), at least 1.
    pub cone_rays: usize,
    /// How expected ranges are computed.
    pub ray_cast: RayCast,
    /// While relocalizing or lost, `sigma_hit_m` is multiplied by this (a
    /// smoother likelihood, so scattered particles find the right basin).
    pub relocalize_sigma_scale: f64,

    // --- visitor down-weighting (beam skipping)
    /// A reading is "nearer than expected" for a particle when it is this
    /// much shorter than the particle's expected range, metres: skipped in
    /// the weighing when most particles agree, and always left out of the
    /// match score the modes are judged on (a visitor, most likely).
    pub skip_margin_m: f64,
    /// A beam is skipped when at least this (weighted) fraction of the
    /// particles finds it nearer than expected.
    pub skip_agree_fraction: f64,
    /// Never skip more than this fraction of the valid beams of a scan.
    pub max_skip_fraction: f64,

    // --- beacons
    /// Standard deviation of a beacon range, metres.
    pub sigma_beacon_m: f64,
    /// Weight of the uniform floor of the beacon likelihood (outliers).
    pub beacon_z_rand: f64,
    /// Readings longer than this are ignored, metres.
    pub beacon_max_range_m: f64,

    // --- augmented MCL (random particle injection)
    /// Smoothing rate of the long-term average likelihood.
    pub alpha_slow: f64,
    /// Smoothing rate of the short-term average likelihood.
    pub alpha_fast: f64,
    /// Most of the particles replaced by random ones in one resampling.
    pub max_inject_fraction: f64,
    /// While relocalizing or lost, at least this fraction of each resampling
    /// is random free-space particles (new places keep being tried).
    pub search_inject_fraction: f64,
    /// Half of those are drawn about the main cluster with this spread in
    /// x and y (metres)...
    pub local_inject_xy_m: f64,
    /// ...and this one in yaw (radians).
    pub local_inject_yaw_rad: f64,

    // --- modes
    /// Time constant of the smoothed match score the modes are judged on
    /// (exponential, on the caller's clock; 0: no smoothing), seconds. In
    /// time, not in updates: a robot standing still gets a scan only when
    /// something changes or every couple of seconds, and must not take ten
    /// of them to notice it was carried away.
    pub match_time_constant_s: f64,
    /// A scan is judged (for Lost, and for converging) only when at least
    /// this many of its beams are informative (an echo, or one the map
    /// predicts) and not skipped: with one or two, a missed echo or a
    /// visitor would look like a lost robot.
    pub judge_min_beams: usize,
    /// Tracking is lost when the smoothed match score stays below this...
    pub lost_match: f64,
    /// ...for this long (caller's clock), seconds.
    pub lost_after_s: f64,
    /// Tracking is lost when the estimate's x or y standard deviation exceeds
    /// this, metres.
    pub lost_std_xy_m: f64,
    /// Relocalizing converges when the main cluster's x and y standard
    /// deviations are below this, metres...
    pub converged_std_xy_m: f64,
    /// ...its yaw standard deviation below this, radians...
    pub converged_std_yaw_rad: f64,
    /// ...it holds at least this fraction of the weight...
    pub converged_cluster_weight: f64,
    /// ...and the smoothed match score has been at least this...
    pub good_match: f64,
    /// ...for this long, seconds.
    pub converge_after_s: f64,
    /// After converging, this many scans update the filter (at the tracking
    /// sharpness) even with the robot standing still, to settle the estimate.
    pub settle_scans: usize,
    /// A relocalization that has not converged after this long starts over
    /// (mode Lost), over the whole free space, seconds.
    pub relocalize_timeout_s: f64,
    /// When tracking is lost, the search starts over the free space within
    /// this of the last estimate (a robot pushed or carried in a museum stays
    /// in the room, or the next): far fewer look-alike places than the whole
    /// floor. 0 searches the whole floor at once; so does the operator's
    /// global localization and a search that timed out. Metres.
    pub relocalize_radius_m: f64,
    /// When tracking is lost, this fraction of the particles stays where the
    /// tracked ones were (drawn from them by weight), the rest is spread for
    /// the search: a robot that only looked lost (a crowd pressing on it)
    /// finds its old pose again at once, a kidnapped one loses it within a
    /// few scans.
    pub relocalize_keep_fraction: f64,
    /// Radius of the main cluster about its centre, metres.
    pub cluster_radius_m: f64,
    /// While tracking, the main cluster stays about the previous one while
    /// that holds at least this fraction of the weight.
    pub cluster_keep_weight: f64,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            cell_m: 0.02,
            robot_radius_m: 0.20,
            collision_margin_m: 0.05,
            collision_likelihood: 1e-3,
            min_particles: 200,
            max_particles: 2000,
            global_particles: 12000,
            max_particles_global: 12000,
            init_particles: 1000,
            kld_err: 0.01,
            kld_z: 2.326,
            kld_bin_xy_m: 0.1,
            kld_bin_yaw_rad: 10f64.to_radians(),
            resample_ess_fraction: 0.5,
            alpha1: 0.05,
            alpha2: 0.02,
            alpha3: 0.02,
            alpha4: 0.02,
            update_min_d_m: 0.05,
            update_min_a_rad: 0.1,
            wheelbase_m: 0.32,
            odom_cal_prior_std: 0.01,
            odom_cal_sigma_rad: 0.03,
            odom_cal_window_m: 1.0,
            odom_cal_anchor_scans: 5,
            odom_cal_forget: 0.995,
            odom_cal_gain: 1.0,
            odom_cal_max: 0.05,
            odom_cal_particle_std: 0.0,
            odom_cal_walk_std: 0.0,
            roughen_xy_m: 0.02,
            roughen_yaw_rad: 0.02,
            sigma_hit_m: 0.03,
            match_sigma_m: 0.03,
            z_hit: 0.85,
            z_short: 0.1,
            z_rand: 0.05,
            lambda_short: 1.0,
            miss_likelihood: 0.05,
            beam_exponent: 0.3,
            relocalize_beam_exponent: 0.1,
            cone_width_rad: 0.35,
            cone_min_max_range_m: 1.2,
            cone_rays: 3,
            ray_cast: RayCast::SphereTrace,
            relocalize_sigma_scale: 2.0,
            skip_margin_m: 0.15,
            skip_agree_fraction: 0.8,
            max_skip_fraction: 0.5,
            sigma_beacon_m: 0.15,
            beacon_z_rand: 0.05,
            beacon_max_range_m: 15.0,
            alpha_slow: 0.001,
            alpha_fast: 0.1,
            max_inject_fraction: 0.1,
            search_inject_fraction: 0.05,
            local_inject_xy_m: 0.25,
            local_inject_yaw_rad: 0.25,
            match_time_constant_s: 0.5,
            judge_min_beams: 3,
            lost_match: 0.35,
            lost_after_s: 1.5,
            lost_std_xy_m: 1.0,
            converged_std_xy_m: 0.15,
            converged_std_yaw_rad: 0.2,
            converged_cluster_weight: 0.9,
            good_match: 0.45,
            converge_after_s: 3.0,
            settle_scans: 10,
            relocalize_timeout_s: 60.0,
            relocalize_radius_m: 8.0,
            relocalize_keep_fraction: 0.3,
            cluster_radius_m: 0.5,
            cluster_keep_weight: 0.2,
        }
    }
}

impl Params {
    /// Refuses a parameter set the filter cannot run with, naming the field.
    pub fn validate(&self) -> Result<(), LocalizerError> {
        let positive = [
            ("cell_m", self.cell_m),
            ("kld_err", self.kld_err),
            ("kld_z", self.kld_z),
            ("kld_bin_xy_m", self.kld_bin_xy_m),
            ("kld_bin_yaw_rad", self.kld_bin_yaw_rad),
            ("sigma_hit_m", self.sigma_hit_m),
            ("match_sigma_m", self.match_sigma_m),
            ("wheelbase_m", self.wheelbase_m),
            ("odom_cal_sigma_rad", self.odom_cal_sigma_rad),
            ("lambda_short", self.lambda_short),
            ("beam_exponent", self.beam_exponent),
            ("relocalize_beam_exponent", self.relocalize_beam_exponent),
            ("relocalize_sigma_scale", self.relocalize_sigma_scale),
            ("sigma_beacon_m", self.sigma_beacon_m),
            ("beacon_max_range_m", self.beacon_max_range_m),
            ("lost_std_xy_m", self.lost_std_xy_m),
            ("converged_std_xy_m", self.converged_std_xy_m),
            ("converged_std_yaw_rad", self.converged_std_yaw_rad),
            ("cluster_radius_m", self.cluster_radius_m),
            ("cone_min_max_range_m", self.cone_min_max_range_m),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(LocalizerError::BadParam(format!(
                    "{name} must be positive and finite, got {v}"
                )));
            }
        }
        let non_negative = [
            ("robot_radius_m", self.robot_radius_m),
            ("collision_margin_m", self.collision_margin_m),
            ("local_inject_xy_m", self.local_inject_xy_m),
            ("local_inject_yaw_rad", self.local_inject_yaw_rad),
            ("alpha1", self.alpha1),
            ("alpha2", self.alpha2),
            ("alpha3", self.alpha3),
            ("alpha4", self.alpha4),
            ("update_min_d_m", self.update_min_d_m),
            ("update_min_a_rad", self.update_min_a_rad),
            ("odom_cal_prior_std", self.odom_cal_prior_std),
            ("odom_cal_walk_std", self.odom_cal_walk_std),
            ("odom_cal_particle_std", self.odom_cal_particle_std),
            ("odom_cal_window_m", self.odom_cal_window_m),
            ("odom_cal_max", self.odom_cal_max),
            ("roughen_xy_m", self.roughen_xy_m),
            ("roughen_yaw_rad", self.roughen_yaw_rad),
            ("z_hit", self.z_hit),
            ("z_short", self.z_short),
            ("z_rand", self.z_rand),
            ("cone_width_rad", self.cone_width_rad),
            ("skip_margin_m", self.skip_margin_m),
            ("lost_after_s", self.lost_after_s),
            ("match_time_constant_s", self.match_time_constant_s),
            ("converge_after_s", self.converge_after_s),
            ("relocalize_timeout_s", self.relocalize_timeout_s),
            ("relocalize_radius_m", self.relocalize_radius_m),
            ("lost_match", self.lost_match),
            ("good_match", self.good_match),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(LocalizerError::BadParam(format!(
                    "{name} must be non-negative and finite, got {v}"
                )));
            }
        }
        let fractions = [
            ("resample_ess_fraction", self.resample_ess_fraction),
            ("collision_likelihood", self.collision_likelihood),
            ("miss_likelihood", self.miss_likelihood),
            ("skip_agree_fraction", self.skip_agree_fraction),
            ("max_skip_fraction", self.max_skip_fraction),
            ("relocalize_keep_fraction", self.relocalize_keep_fraction),
            ("beacon_z_rand", self.beacon_z_rand),
            ("alpha_slow", self.alpha_slow),
            ("alpha_fast", self.alpha_fast),
            ("max_inject_fraction", self.max_inject_fraction),
            ("search_inject_fraction", self.search_inject_fraction),
            ("converged_cluster_weight", self.converged_cluster_weight),
            ("cluster_keep_weight", self.cluster_keep_weight),
            ("odom_cal_forget", self.odom_cal_forget),
            ("odom_cal_gain", self.odom_cal_gain),
        ];
        for (name, v) in fractions {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return Err(LocalizerError::BadParam(format!(
                    "{name} must be in [0, 1], got {v}"
                )));
            }
        }
        if self.z_hit + self.z_short + self.z_rand <= 0.0 {
            return Err(LocalizerError::BadParam(
                "z_hit + z_short + z_rand must be positive".into(),
            ));
        }
        if self.z_rand <= 0.0 && self.z_short <= 0.0 {
            return Err(LocalizerError::BadParam(
                "z_rand or z_short must be positive (a beam likelihood of 0 kills every particle)"
                    .into(),
            ));
        }
        if self.min_particles == 0 {
            return Err(LocalizerError::BadParam(
                "min_particles must be at least 1".into(),
            ));
        }
        if self.max_particles < self.min_particles {
            return Err(LocalizerError::BadParam(format!(
                "max_particles {} is below min_particles {}",
                self.max_particles, self.min_particles
            )));
        }
        if self.max_particles_global < self.max_particles {
            return Err(LocalizerError::BadParam(format!(
                "max_particles_global {} is below max_particles {}",
                self.max_particles_global, self.max_particles
            )));
        }
        if self.global_particles == 0 || self.init_particles == 0 {
            return Err(LocalizerError::BadParam(
                "global_particles and init_particles must be at least 1".into(),
            ));
        }
        for (name, v) in [
            ("max_particles_global", self.max_particles_global),
            ("global_particles", self.global_particles),
            ("init_particles", self.init_particles),
        ] {
            if v > MAX_PARTICLES {
                return Err(LocalizerError::BadParam(format!(
                    "{name} {v} is above {MAX_PARTICLES}"
                )));
            }
        }
        if self.cone_rays == 0 || self.cone_rays > 64 {
            return Err(LocalizerError::BadParam("cone_rays must be 1 to 64".into()));
        }
        if self.alpha_slow >= self.alpha_fast && self.alpha_fast > 0.0 {
            return Err(LocalizerError::BadParam(format!(
                "alpha_slow {} must be below alpha_fast {}",
                self.alpha_slow, self.alpha_fast
            )));
        }
        Ok(())
    }
}
