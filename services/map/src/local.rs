//! Sensed obstacles the local planner asks the map to keep, with the seed's
//! forgetting factor: every update is one cycle; an obstacle not seen again
//! for `forget_cycles` cycles is dropped, so phantoms and moved obstacles do
//! not block forever.

use crate::geom::Point;
use crate::inflate::Circle;

/// One kept obstacle.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalObstacle {
    pub circle: Circle,
    /// Tracking id from the sensing layer, 0 when untracked.
    pub id: u64,
    /// Cycles since it was last seen.
    pub unseen_cycles: u32,
}

/// One sensed obstacle as reported.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sighting {
    pub center: Point,
    pub radius_m: f64,
    pub id: u64,
}

/// The kept set.
#[derive(Debug, Clone)]
pub struct LocalObstacles {
    pub forget_cycles: u32,
    pub items: Vec<LocalObstacle>,
}

impl LocalObstacles {
    pub fn new(forget_cycles: u32) -> Self {
        LocalObstacles {
            forget_cycles: forget_cycles.max(1),
            items: Vec::new(),
        }
    }

    /// One cycle: refreshes what is seen again (same tracking id, or an
    /// untracked sighting overlapping a kept one), adds the new ones, ages and
    /// forgets the rest. Returns true when the set changed (added, moved or
    /// dropped), false when it only refreshed counters.
    pub fn update(&mut self, sightings: &[Sighting]) -> bool {
        let mut changed = false;
        let mut refreshed = vec![false; self.items.len()];
        for s in sightings {
            if !(s.radius_m.is_finite()
                && s.radius_m >= 0.0
                && s.center.x.is_finite()
                && s.center.y.is_finite())
            {
                continue;
            }
            let found = self.items.iter().position(|o| {
                if s.id != 0 || o.id != 0 {
                    s.id == o.id
                } else {
                    (o.circle.center - s.center).norm() <= o.circle.radius_m.max(s.radius_m)
                }
            });
            let circle = Circle {
                center: s.center,
                radius_m: s.radius_m,
            };
            match found {
                Some(i) if i < refreshed.len() => {
                    changed |= self.items[i].circle != circle;
                    self.items[i].circle = circle;
                    self.items[i].unseen_cycles = 0;
                    refreshed[i] = true;
                }
                Some(_) => {} // a duplicate of something added this cycle
                None => {
                    self.items.push(LocalObstacle {
                        circle,
                        id: s.id,
                        unseen_cycles: 0,
                    });
                    changed = true;
                }
            }
        }
        for (i, o) in self.items.iter_mut().enumerate() {
            if i < refreshed.len() && !refreshed[i] {
                o.unseen_cycles += 1;
            }
        }
        let before = self.items.len();
        let limit = self.forget_cycles;
        self.items.retain(|o| o.unseen_cycles < limit);
        changed || self.items.len() != before
    }

    /// The kept obstacles as circles.
    pub fn circles(&self) -> Vec<Circle> {
        self.items.iter().map(|o| o.circle).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(x: f64, y: f64, id: u64) -> Sighting {
        Sighting {
            center: Point::new(x, y),
            radius_m: 0.2,
            id,
        }
    }

    #[test]
    fn fades_after_forget_cycles_unless_seen_again() {
        let mut kept = LocalObstacles::new(10);
        assert!(kept.update(&[at(1.0, 1.0, 0)]));
        for cycle in 1..10 {
            assert!(!kept.update(&[]), "cycle {cycle}: only ages");
            assert_eq!(kept.items.len(), 1);
        }
        assert!(kept.update(&[]), "10th unseen cycle drops it");
        assert!(kept.items.is_empty());

        kept.update(&[at(1.0, 1.0, 0)]);
        for _ in 0..9 {
            kept.update(&[]);
        }
        kept.update(&[at(1.05, 1.0, 0)]); // seen again, slightly moved: refreshed
        for _ in 0..9 {
            kept.update(&[]);
        }
        assert_eq!(kept.items.len(), 1);
    }

    #[test]
    fn tracked_ids_match_by_id() {
        let mut kept = LocalObstacles::new(3);
        kept.update(&[at(1.0, 1.0, 7), at(1.0, 1.0, 8)]);
        assert_eq!(kept.items.len(), 2);
        assert!(kept.update(&[at(3.0, 1.0, 7)]), "7 moved");
        assert_eq!(kept.items.len(), 2);
        kept.update(&[at(3.0, 1.0, 7)]);
        kept.update(&[at(3.0, 1.0, 7)]);
        assert_eq!(kept.items.len(), 1);
        assert_eq!(kept.items[0].id, 7);
    }
}
