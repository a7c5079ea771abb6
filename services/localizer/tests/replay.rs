//! A recording written by the simulator, replayed in the benchmark's format.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod support;

use guia_localizer::{Params, Pose};
use support::replay::{replay, write_recording};
use support::sim::{Realism, Sim, World};

#[test]
fn a_written_recording_replays() {
    let dir = std::env::temp_dir().join(format!("guia-localizer-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("tour.jsonl");
    let world = World::hall();
    let realism = Realism {
        visitors: 2,
        ..Realism::default()
    };
    let mut sim = Sim::new(
        world,
        Pose::new(1.2, 1.2, 0.0),
        World::hall_loop(),
        realism,
        3,
    );
    write_recording(&mut sim, 40.0, &path).unwrap();
    let r = replay(&path, Params::default(), 1).unwrap();
    eprintln!("{r:?}");
    assert!(r.scans >= 390, "{r:?}");
    assert!(
        r.pose_error_p95_m < 0.06 && r.pose_error_max_m < 0.15,
        "{r:?}"
    );
    assert_eq!(r.not_tracking_scans, 0);
    // A broken file names its line.
    std::fs::write(dir.join("bad.jsonl"), "{\"map\":{}}\n").unwrap();
    let e = replay(&dir.join("bad.jsonl"), Params::default(), 1).unwrap_err();
    assert!(e.contains("line 1"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}
