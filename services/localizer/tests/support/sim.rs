//! A small synthetic world for the localizer's tests and benchmark: halls of
//! rotated cases, a differential-drive robot driving waypoints with drifting
//! odometry (wheel slip, a wheel-diameter and a wheelbase error), the
//! 16-sensor ring cast against the true geometry by exact segment and circle
//! intersection (independent of the library's distance field), noise, missed
//! echoes and walking visitors.

#![allow(dead_code)]

use guia_localizer::{BeaconReading, Beam, MapGeometry, Pose};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::{PI, TAU};

/// Robot radius, metres.
pub const RADIUS_M: f64 = 0.20;
/// Wheelbase, metres.
pub const WHEELBASE_M: f64 = 0.35;

/// A standard normal sample.
pub fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.gen::<f64>().max(1e-300);
    let u2: f64 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (TAU * u2).cos()
}

/// A `w` x `h` rectangle centred at (cx, cy), rotated by `yaw`.
pub fn rect(cx: f64, cy: f64, w: f64, h: f64, yaw: f64) -> Vec<[f64; 2]> {
    let (s, c) = yaw.sin_cos();
    [
        [-w / 2.0, -h / 2.0],
        [w / 2.0, -h / 2.0],
        [w / 2.0, h / 2.0],
        [-w / 2.0, h / 2.0],
    ]
    .iter()
    .map(|p| [cx + c * p[0] - s * p[1], cy + s * p[0] + c * p[1]])
    .collect()
}

/// The true geometry: the map plus its segments for exact ray casting.
#[derive(Debug, Clone)]
pub struct World {
    pub map: MapGeometry,
    segments: Vec<[f64; 4]>,
}

impl World {
    pub fn new(map: MapGeometry) -> Self {
        let (w, h, m) = (map.width_m, map.height_m, map.wall_m);
        let mut segments = vec![
            [m, m, w - m, m],
            [w - m, m, w - m, h - m],
            [w - m, h - m, m, h - m],
            [m, h - m, m, m],
        ];
        for poly in &map.polygons {
            for i in 0..poly.len() {
                let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
                segments.push([a[0], a[1], b[0], b[1]]);
            }
        }
        Self { map, segments }
    }

    /// The tests' hall: 12 x 8 m, nine cases of different sizes and angles
    /// about a loop 1 m from the walls, and a small thing by each corner.
    pub fn hall() -> Self {
        let polygons = vec![
            rect(3.0, 2.5, 1.0, 0.5, 0.35),
            rect(6.2, 2.4, 0.6, 0.6, 0.7),
            rect(9.0, 2.6, 1.4, 0.4, -0.25),
            rect(9.7, 4.2, 0.5, 1.2, 0.15),
            rect(8.8, 5.5, 0.8, 0.5, 1.1),
            rect(6.0, 5.7, 1.6, 0.5, -0.1),
            rect(2.9, 5.4, 0.7, 0.7, 0.3),
            rect(2.3, 4.0, 0.4, 0.9, -0.5),
            rect(6.0, 4.0, 0.9, 0.9, 0.0),
            // Something different in each corner (a bench, a pillar, a
            // plinth, a bin), so the corners do not all look alike.
            rect(0.45, 2.2, 0.5, 1.0, 0.0),
            rect(11.45, 0.55, 0.3, 0.3, 0.0),
            vec![[11.8, 6.7], [11.8, 7.8], [10.9, 7.8]],
            rect(2.4, 7.55, 0.25, 0.25, 0.6),
        ];
        World::new(MapGeometry {
            width_m: 12.0,
            height_m: 8.0,
            wall_m: 0.2,
            polygons,
        })
    }

    /// The loop of waypoints of [`World::hall`] (about 30 m a lap).
    pub fn hall_loop() -> Vec<[f64; 2]> {
        vec![
            [1.2, 1.2],
            [6.0, 1.25],
            [10.8, 1.2],
            [10.8, 4.0],
            [10.8, 6.8],
            [6.0, 6.8],
            [1.2, 6.8],
            [1.2, 4.0],
        ]
    }

    /// A museum-sized hall: 20 x 15 m with `n` rotated cases on a jittered
    /// grid (the benchmark's map).
    pub fn museum(n: usize, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (cols, rows) = (6usize, n.div_ceil(6));
        let mut polygons = Vec::new();
        for k in 0..n {
            let (i, j) = (k % cols, k / cols);
            let cx = 2.0 + (i as f64 + 0.5) * 16.0 / cols as f64 + rng.gen_range(-0.4..0.4);
            let cy = 2.0 + (j as f64 + 0.5) * 11.0 / rows as f64 + rng.gen_range(-0.3..0.3);
            polygons.push(rect(
                cx,
                cy,
                rng.gen_range(0.4..1.4),
                rng.gen_range(0.3..0.8),
                rng.gen_range(-PI..PI),
            ));
        }
        World::new(MapGeometry {
            width_m: 20.0,
            height_m: 15.0,
            wall_m: 0.2,
            polygons,
        })
    }

    /// Exact range from (ox, oy) along the unit direction (dx, dy) to the
    /// first segment or disc, capped at `max_m`.
    pub fn cast(
        &self,
        ox: f64,
        oy: f64,
        dx: f64,
        dy: f64,
        max_m: f64,
        discs: &[([f64; 2], f64)],
    ) -> f64 {
        let mut best = max_m;
        for s in &self.segments {
            let (ex, ey) = (s[2] - s[0], s[3] - s[1]);
            let den = dx * ey - dy * ex;
            if den.abs() < 1e-12 {
                continue;
            }
            let (wx, wy) = (s[0] - ox, s[1] - oy);
            let t = (wx * ey - wy * ex) / den;
            let u = (wx * dy - wy * dx) / den;
            if t >= 0.0 && (0.0..=1.0).contains(&u) && t < best {
                best = t;
            }
        }
        for (c, r) in discs {
            let (fx, fy) = (ox - c[0], oy - c[1]);
            let b = fx * dx + fy * dy;
            let cc = fx * fx + fy * fy - r * r;
            let disc = b * b - cc;
            if disc >= 0.0 {
                let t = -b - disc.sqrt();
                if t >= 0.0 && t < best {
                    best = t;
                }
            }
        }
        best
    }

    /// Clearance of a point: distance to the nearest segment (and inside
    /// test of the polygons), for placing things in free space.
    pub fn clearance(&self, p: [f64; 2]) -> f64 {
        let inside = self
            .map
            .polygons
            .iter()
            .any(|poly| guia_localizer::field::point_in_polygon(p, poly));
        let (w, h, m) = (self.map.width_m, self.map.height_m, self.map.wall_m);
        if inside || p[0] < m || p[1] < m || p[0] > w - m || p[1] > h - m {
            return 0.0;
        }
        self.segments
            .iter()
            .map(|s| {
                let (ex, ey) = (s[2] - s[0], s[3] - s[1]);
                let t = (((p[0] - s[0]) * ex + (p[1] - s[1]) * ey) / (ex * ex + ey * ey))
                    .clamp(0.0, 1.0);
                (p[0] - s[0] - t * ex).hypot(p[1] - s[1] - t * ey)
            })
            .fold(f64::INFINITY, f64::min)
    }
}

/// One sensor of the ring.
#[derive(Debug, Clone, Copy)]
pub struct Sensor {
    pub bearing_rad: f64,
    pub max_range_m: f64,
    /// Full cone width, radians (0: a single ray).
    pub cone_rad: f64,
}

/// The robot's ring: 8 ultrasonic (2 m, 0.35 rad cones) at 2πi/8 and 8
/// infrared (0.8 m, narrow) between.
pub fn ring() -> Vec<Sensor> {
    let mut v = Vec::new();
    for i in 0..8 {
        v.push(Sensor {
            bearing_rad: TAU * i as f64 / 8.0,
            max_range_m: 2.0,
            cone_rad: 0.35,
        });
        v.push(Sensor {
            bearing_rad: TAU * (i as f64 + 0.5) / 8.0,
            max_range_m: 0.8,
            cone_rad: 0.0,
        });
    }
    v
}

/// What the simulated sensors and odometry get wrong.
#[derive(Debug, Clone, Copy)]
pub struct Realism {
    pub range_sigma_m: f64,
    pub miss_probability: f64,
    /// Slip: per-wheel noise, metres per sqrt(metre).
    pub slip_m_per_sqrt_m: f64,
    /// Left wheel diameter error (fraction).
    pub wheel_error: f64,
    /// Wheelbase error (fraction).
    pub wheelbase_error: f64,
    pub visitors: usize,
}

impl Default for Realism {
    fn default() -> Self {
        Self {
            range_sigma_m: 0.02,
            miss_probability: 0.05,
            slip_m_per_sqrt_m: 0.02,
            wheel_error: 0.004,
            wheelbase_error: 0.01,
            visitors: 0,
        }
    }
}

/// A walking visitor: a disc heading for a goal.
#[derive(Debug, Clone, Copy)]
pub struct Visitor {
    pub pos: [f64; 2],
    pub goal: [f64; 2],
}

/// The simulated robot in its world.
pub struct Sim {
    pub world: World,
    pub truth: Pose,
    pub odom: Pose,
    pub realism: Realism,
    pub rng: ChaCha8Rng,
    pub waypoints: Vec<[f64; 2]>,
    pub next_wp: usize,
    pub visitors: Vec<Visitor>,
    pub t_s: f64,
    pub travelled_m: f64,
    pub speed_m_s: f64,
    ring: Vec<Sensor>,
}

impl Sim {
    pub fn new(
        world: World,
        start: Pose,
        waypoints: Vec<[f64; 2]>,
        realism: Realism,
        seed: u64,
    ) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
        let mut sim = Sim {
            world,
            truth: start,
            odom: Pose::new(0.0, 0.0, 0.0),
            realism,
            rng: ChaCha8Rng::seed_from_u64(0),
            waypoints,
            next_wp: 0,
            visitors: Vec::new(),
            t_s: 0.0,
            travelled_m: 0.0,
            speed_m_s: 0.5,
            ring: ring(),
        };
        for _ in 0..realism.visitors {
            let pos = sim.free_point(&mut rng, 0.4);
            let goal = sim.free_point(&mut rng, 0.4);
            sim.visitors.push(Visitor { pos, goal });
        }
        sim.rng = rng;
        sim
    }

    fn free_point(&self, rng: &mut ChaCha8Rng, clearance: f64) -> [f64; 2] {
        let (w, h) = (self.world.map.width_m, self.world.map.height_m);
        for _ in 0..10_000 {
            let p = [rng.gen_range(0.0..w), rng.gen_range(0.0..h)];
            if self.world.clearance(p) >= clearance {
                return p;
            }
        }
        [w / 2.0, h / 2.0]
    }

    /// A random pose with `clearance` of free space, for kidnapping.
    pub fn random_free_pose(&mut self, clearance: f64) -> Pose {
        let mut rng = self.rng.clone();
        let p = self.free_point(&mut rng, clearance);
        let yaw = rng.gen_range(-PI..PI);
        self.rng = rng;
        Pose::new(p[0], p[1], yaw)
    }

    /// Drives one step of `dt_s` towards the next waypoint (or stands still
    /// with `drive == false`); updates the truth, the drifting odometry and
    /// the visitors.
    pub fn step(&mut self, dt_s: f64, drive: bool) {
        self.t_s += dt_s;
        self.move_visitors(dt_s);
        if !drive || self.waypoints.is_empty() {
            return;
        }
        let wp = self.waypoints[self.next_wp];
        let (dx, dy) = (wp[0] - self.truth.x, wp[1] - self.truth.y);
        if dx.hypot(dy) < 0.15 {
            self.next_wp = (self.next_wp + 1) % self.waypoints.len();
            return;
        }
        let err = guia_localizer::pose::angle_diff(dy.atan2(dx), self.truth.yaw);
        let w = (2.0 * err).clamp(-1.2, 1.2);
        let v = if err.abs() > 0.6 {
            0.0
        } else {
            self.speed_m_s * (1.0 - err.abs() / 0.6).max(0.2)
        };
        self.drive(v * dt_s, w * dt_s);
    }

    /// Moves the robot by `ds` forward and `dyaw` (true motion), and the
    /// odometry by what its wheels say.
    pub fn drive(&mut self, ds: f64, dyaw: f64) {
        let b = WHEELBASE_M;
        let (dl, dr) = (ds - dyaw * b / 2.0, ds + dyaw * b / 2.0);
        let k = self.realism.slip_m_per_sqrt_m;
        let dl_m =
            (dl + k * dl.abs().sqrt() * gauss(&mut self.rng)) * (1.0 + self.realism.wheel_error);
        let dr_m = dr + k * dr.abs().sqrt() * gauss(&mut self.rng);
        let ds_o = 0.5 * (dl_m + dr_m);
        let dyaw_o = (dr_m - dl_m) / (b * (1.0 + self.realism.wheelbase_error));
        self.truth = self.truth.compose(&arc(ds, dyaw));
        self.odom = self.odom.compose(&arc(ds_o, dyaw_o));
        self.travelled_m += ds.abs();
    }

    fn move_visitors(&mut self, dt_s: f64) {
        let mut rng = self.rng.clone();
        let robot = [self.truth.x, self.truth.y];
        for i in 0..self.visitors.len() {
            let v = self.visitors[i];
            let (dx, dy) = (v.goal[0] - v.pos[0], v.goal[1] - v.pos[1]);
            let d = dx.hypot(dy);
            if d < 0.2 {
                self.visitors[i].goal = self.free_point(&mut rng, 0.4);
                continue;
            }
            let step = (0.7 * dt_s).min(d);
            let next = [v.pos[0] + dx / d * step, v.pos[1] + dy / d * step];
            // Visitors keep clear of the robot.
            if (next[0] - robot[0]).hypot(next[1] - robot[1]) > RADIUS_M + 0.35 {
                self.visitors[i].pos = next;
            }
        }
        self.rng = rng;
    }

    /// How many sensors of the ring would see map structure (noise-free,
    /// no visitors) from `pose`.
    pub fn structure_count(&self, pose: &Pose) -> usize {
        self.ring
            .iter()
            .filter(|s| {
                let (sb, cb) = s.bearing_rad.sin_cos();
                let m = pose.transform_point([RADIUS_M * cb, RADIUS_M * sb]);
                let a = pose.yaw + s.bearing_rad;
                self.world
                    .cast(m[0], m[1], a.cos(), a.sin(), s.max_range_m, &[])
                    < s.max_range_m
            })
            .count()
    }

    /// One scan of the ring at the true pose.
    pub fn scan(&mut self) -> Vec<Beam> {
        let discs: Vec<([f64; 2], f64)> = self.visitors.iter().map(|v| (v.pos, 0.25)).collect();
        let ring = self.ring.clone();
        ring.iter()
            .map(|s| {
                let (sb, cb) = s.bearing_rad.sin_cos();
                let m = self.truth.transform_point([RADIUS_M * cb, RADIUS_M * sb]);
                let rays = if s.cone_rad > 0.0 { 9 } else { 1 };
                let mut r = s.max_range_m;
                for k in 0..rays {
                    let off = if rays == 1 {
                        0.0
                    } else {
                        -s.cone_rad / 2.0 + s.cone_rad * k as f64 / (rays - 1) as f64
                    };
                    let a = self.truth.yaw + s.bearing_rad + off;
                    r = r.min(
                        self.world
                            .cast(m[0], m[1], a.cos(), a.sin(), s.max_range_m, &discs),
                    );
                }
                let missed = self.rng.gen::<f64>() < self.realism.miss_probability;
                let noisy = (r + self.realism.range_sigma_m * gauss(&mut self.rng)).max(0.0);
                let hit = !missed && r < s.max_range_m && noisy < s.max_range_m;
                Beam {
                    bearing_rad: s.bearing_rad,
                    mount_m: RADIUS_M,
                    range_m: if hit { noisy } else { s.max_range_m },
                    max_range_m: s.max_range_m,
                    hit,
                }
            })
            .collect()
    }

    /// Beacon ranges (σ 0.15 m) from the beacons within 15 m in line of
    /// sight of the robot's centre.
    pub fn beacons(&mut self, beacons: &[[f64; 2]]) -> Vec<BeaconReading> {
        let mut out = Vec::new();
        for b in beacons {
            let (dx, dy) = (b[0] - self.truth.x, b[1] - self.truth.y);
            let d = dx.hypot(dy);
            if !(1e-6..=15.0).contains(&d) {
                continue;
            }
            if self
                .world
                .cast(self.truth.x, self.truth.y, dx / d, dy / d, d, &[])
                < d - 1e-6
            {
                continue;
            }
            out.push(BeaconReading {
                position: *b,
                range_m: d + 0.15 * gauss(&mut self.rng),
            });
        }
        out
    }
}

/// The pose change of driving `ds` along an arc turning `dyaw`.
fn arc(ds: f64, dyaw: f64) -> Pose {
    if dyaw.abs() < 1e-9 {
        return Pose::new(ds, 0.0, 0.0);
    }
    let r = ds / dyaw;
    Pose::new(r * dyaw.sin(), r * (1.0 - dyaw.cos()), dyaw)
}

/// The p-th quantile (0..1) of some values.
pub fn quantile(values: &[f64], p: f64) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// A route of `n` waypoints through `world`, each straight leg keeping
/// `clearance_m` from every obstacle (checked every 5 cm).
pub fn random_route(world: &World, n: usize, clearance_m: f64, seed: u64) -> Vec<[f64; 2]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (w, h) = (world.map.width_m, world.map.height_m);
    let mut route: Vec<[f64; 2]> = Vec::new();
    let mut tries = 0;
    while route.len() < n && tries < 200_000 {
        tries += 1;
        let p = [rng.gen_range(0.0..w), rng.gen_range(0.0..h)];
        if world.clearance(p) < clearance_m {
            continue;
        }
        if let Some(q) = route.last() {
            let d = (p[0] - q[0]).hypot(p[1] - q[1]);
            if !(1.0..=6.0).contains(&d) {
                continue;
            }
            let steps = (d / 0.05).ceil() as usize;
            let clear = (0..=steps).all(|k| {
                let t = k as f64 / steps as f64;
                world.clearance([q[0] + t * (p[0] - q[0]), q[1] + t * (p[1] - q[1])]) >= clearance_m
            });
            if !clear {
                continue;
            }
        }
        route.push(p);
    }
    route
}
