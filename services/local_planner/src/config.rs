//! The local planner's parameters (the seed's Appendix B
//! `planificador_local`, in SI units) and their validation.

/// Every tunable of the local planner. Defaults are the seed's.
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    /// Spacing of the setpoints (`dist_punto`, 40 cm).
    pub point_spacing_m: f64,
    /// Sensor range: obstacles beyond it are ignored (`radio_sensores`, 2 m).
    pub sensor_radius_m: f64,
    /// Radius of the dodge search (`radio_busqueda`, 3 m).
    pub search_radius_m: f64,
    /// Length at the end of each batch that is checked but held back and
    /// rechecked with the next batch (`diff_solapado`, 50 cm).
    pub overlap_diff_m: f64,
    /// The next batch is made when the robot is this much more than
    /// `overlap_diff_m` from the end of what it was sent; also the distance
    /// at which a setpoint counts as passed (`margen_solapado`, 10 cm).
    pub overlap_margin_m: f64,
    /// Distance to the goal that counts as arrived (`margen_objetivo`, 20 cm).
    pub goal_margin_m: f64,
    /// Waypoints nearer than this to the robot when a goal starts are
    /// skipped, and dodge targets nearer than this are moved on
    /// (`distancia_obj_min`, 40 cm).
    pub min_goal_distance_m: f64,
    /// Farther than this from the global path, ask for a global replan
    /// (`desvio_maximo`, 1.5 m).
    pub max_deviation_m: f64,
    /// Default local safety distance (`dist_seguridad`, 60 cm).
    pub safety_m: f64,
    /// The local safety distance is never reduced below this.
    pub min_safety_m: f64,
    /// Percent by which each blocked retry reduces the local safety.
    pub reduce_percent: f64,
    /// Robot radius (`radio_robot`, 20 cm).
    pub robot_radius_m: f64,
    /// Local retries before asking the global planner (`max_replan`, 3).
    pub max_replan: u32,
    /// Most setpoints in one batch (`tam_lista_obj_punto`, 20).
    pub setpoint_list_size: usize,
    /// Cell of the local grid.
    pub cell_m: f64,
    /// Speed allowed far from obstacles.
    pub max_speed_m_s: f64,
    /// Speed allowed at the edge of the safety band.
    pub min_speed_m_s: f64,
    /// Clearance beyond the safety band at which the speed reaches the max.
    pub slow_clearance_m: f64,
    /// How long a global replan may take before the planner reports blocked.
    pub plan_timeout_s: f64,
    /// Sensed obstacles (people) keep at least this safety distance however
    /// far the local safety is reduced: reductions open doors in the map,
    /// never a squeeze past a visitor.
    pub person_gap_m: f64,
    /// A sensed obstacle closer than this plus the braking distance to what
    /// the base drives next (its queued setpoints) stops the robot at once.
    pub stop_gap_m: f64,
    /// Deceleration the base brakes with (for the braking distance).
    pub brake_decel_m_s2: f64,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            point_spacing_m: 0.40,
            sensor_radius_m: 2.0,
            search_radius_m: 3.0,
            overlap_diff_m: 0.50,
            overlap_margin_m: 0.10,
            goal_margin_m: 0.20,
            min_goal_distance_m: 0.40,
            max_deviation_m: 1.50,
            safety_m: 0.60,
            min_safety_m: 0.05,
            reduce_percent: 20.0,
            robot_radius_m: 0.20,
            max_replan: 3,
            setpoint_list_size: 20,
            cell_m: 0.02,
            max_speed_m_s: 0.5,
            min_speed_m_s: 0.1,
            slow_clearance_m: 0.5,
            plan_timeout_s: 5.0,
            person_gap_m: 0.15,
            stop_gap_m: 0.10,
            brake_decel_m_s2: 0.5,
        }
    }
}

impl Params {
    /// Checks every field; the error names the flag and the bad value.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("point-spacing-m", self.point_spacing_m),
            ("sensor-radius-m", self.sensor_radius_m),
            ("search-radius-m", self.search_radius_m),
            ("goal-margin-m", self.goal_margin_m),
            ("max-deviation-m", self.max_deviation_m),
            ("robot-radius-m", self.robot_radius_m),
            ("cell-m", self.cell_m),
            ("max-speed-m-s", self.max_speed_m_s),
            ("min-speed-m-s", self.min_speed_m_s),
            ("slow-clearance-m", self.slow_clearance_m),
            ("plan-timeout-s", self.plan_timeout_s),
            ("brake-decel-m-s2", self.brake_decel_m_s2),
        ];
        let non_negative = [
            ("overlap-diff-m", self.overlap_diff_m),
            ("overlap-margin-m", self.overlap_margin_m),
            ("min-goal-distance-m", self.min_goal_distance_m),
            ("safety-m", self.safety_m),
            ("min-safety-m", self.min_safety_m),
            ("person-gap-m", self.person_gap_m),
            ("stop-gap-m", self.stop_gap_m),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("--{name}={v}: must be a positive number"));
            }
        }
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("--{name}={v}: must be zero or more"));
            }
        }
        if !(self.reduce_percent > 0.0 && self.reduce_percent < 100.0) {
            return Err(format!(
                "--reduce-percent={}: must be in (0, 100)",
                self.reduce_percent
            ));
        }
        if self.search_radius_m < self.sensor_radius_m {
            return Err(format!(
                "--search-radius-m={} is smaller than --sensor-radius-m={}",
                self.search_radius_m, self.sensor_radius_m
            ));
        }
        if self.min_safety_m > self.safety_m {
            return Err(format!(
                "--min-safety-m={} is larger than --safety-m={}",
                self.min_safety_m, self.safety_m
            ));
        }
        if self.min_speed_m_s > self.max_speed_m_s {
            return Err(format!(
                "--min-speed-m-s={} is larger than --max-speed-m-s={}",
                self.min_speed_m_s, self.max_speed_m_s
            ));
        }
        if self.setpoint_list_size == 0 {
            return Err("--setpoint-list-size=0: must be at least 1".into());
        }
        if self.search_radius_m / self.cell_m > 2000.0 {
            return Err(format!(
                "--cell-m={} is too fine for --search-radius-m={} (over 4000 x 4000 cells)",
                self.cell_m, self.search_radius_m
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_errors_name_the_flag() {
        assert_eq!(Params::default().validate(), Ok(()));
        let bad = Params {
            point_spacing_m: 0.0,
            ..Params::default()
        };
        assert_eq!(
            bad.validate(),
            Err("--point-spacing-m=0: must be a positive number".into())
        );
        let bad = Params {
            search_radius_m: 1.0,
            ..Params::default()
        };
        assert!(bad
            .validate()
            .unwrap_err()
            .starts_with("--search-radius-m=1 is smaller"));
        let bad = Params {
            safety_m: f64::NAN,
            ..Params::default()
        };
        assert!(bad.validate().unwrap_err().starts_with("--safety-m=NaN"));
    }
}
