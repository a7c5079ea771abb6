//! `--param NAME=VALUE`: every number of the filter's [`Params`] from the
//! command line (and so from a deploy manifest), by its field name
//! (`robot_radius_m` has its own flag; `ray_cast` stays the filter's own).
//! A test checks that every numeric field of `Params` is here.

use guia_localizer::Params;

macro_rules! fields {
    (f64: [$($f:ident),* $(,)?], usize: [$($u:ident),* $(,)?]) => {
        /// The names `--param` takes.
        pub const NAMES: &[&str] = &[$(stringify!($f),)* $(stringify!($u),)*];

        fn set_one(p: &mut Params, name: &str, value: &str) -> Result<(), String> {
            match name {
                $(stringify!($f) => p.$f = value.parse::<f64>().map_err(|e| format!("{name}={value}: {e}"))?,)*
                $(stringify!($u) => p.$u = value.parse::<usize>().map_err(|e| format!("{name}={value}: {e}"))?,)*
                _ => return Err(format!("--param {name}: no such parameter (one of: {})", NAMES.join(", "))),
            }
            Ok(())
        }
    };
}

fields!(
    f64: [
        cell_m, collision_margin_m, collision_likelihood, kld_err, kld_z, kld_bin_xy_m,
        kld_bin_yaw_rad, resample_ess_fraction, alpha1, alpha2, alpha3, alpha4, update_min_d_m,
        update_min_a_rad, wheelbase_m, odom_cal_prior_std, odom_cal_sigma_rad,
        odom_cal_window_m, odom_cal_gain, odom_cal_forget, odom_cal_max, odom_cal_particle_std,
        odom_cal_walk_std, roughen_xy_m, roughen_yaw_rad, sigma_hit_m, match_sigma_m, z_hit,
        z_short, z_rand, lambda_short, miss_likelihood, beam_exponent,
        relocalize_beam_exponent, cone_width_rad, cone_min_max_range_m, relocalize_sigma_scale,
        skip_margin_m, skip_agree_fraction, max_skip_fraction, sigma_beacon_m,
        beacon_z_rand, beacon_max_range_m, alpha_slow, alpha_fast, max_inject_fraction,
        search_inject_fraction, local_inject_xy_m, local_inject_yaw_rad, match_time_constant_s,
        lost_match, lost_after_s, lost_std_xy_m, converged_std_xy_m, converged_std_yaw_rad,
        converged_cluster_weight, good_match, converge_after_s, relocalize_timeout_s,
        relocalize_radius_m, relocalize_keep_fraction, cluster_radius_m, cluster_keep_weight,
    ],
    usize: [
        min_particles, max_particles, global_particles, max_particles_global, init_particles,
        odom_cal_anchor_scans, cone_rays, judge_min_beams, settle_scans,
    ]
);

/// Applies `NAME=VALUE` settings in order; the result is validated by the caller.
pub fn apply(params: &mut Params, settings: &[String]) -> Result<(), String> {
    for setting in settings {
        let (name, value) = setting
            .split_once('=')
            .ok_or_else(|| format!("--param {setting:?}: expected NAME=VALUE"))?;
        set_one(params, name.trim(), value.trim())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_number_of_params_can_be_set() {
        let debug = format!("{:?}", Params::default());
        let fields: Vec<&str> = debug
            .trim_start_matches("Params {")
            .split(", ")
            .filter_map(|kv| kv.split(':').next())
            .map(str::trim)
            .filter(|name| !matches!(*name, "robot_radius_m" | "ray_cast"))
            .collect();
        let missing: Vec<&&str> = fields.iter().filter(|f| !NAMES.contains(f)).collect();
        assert!(missing.is_empty(), "not settable with --param: {missing:?}");
    }

    #[test]
    fn sets_by_name_and_names_what_is_wrong() {
        let mut p = Params::default();
        apply(
            &mut p,
            &["max_particles=3000".into(), "lost_after_s = 4".into()],
        )
        .unwrap();
        assert_eq!((p.max_particles, p.lost_after_s), (3000, 4.0));
        let e = apply(&mut p, &["max_particle=1".into()]).unwrap_err();
        assert!(
            e.contains("no such parameter") && e.contains("max_particles"),
            "{e}"
        );
        let e = apply(&mut p, &["min_particles=-1".into()]).unwrap_err();
        assert!(e.starts_with("min_particles=-1"), "{e}");
        assert!(apply(&mut p, &["cell_m".into()])
            .unwrap_err()
            .contains("NAME=VALUE"));
    }
}
