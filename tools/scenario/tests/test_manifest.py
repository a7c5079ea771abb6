"""The run's manifest and default start, and the report, without a mesh."""

import math
import tomllib

import pytest
from guia_scenario.manifest import (
    Overrides,
    ScenarioError,
    apply_overrides,
    dumps,
    first_goal_pose,
    load_manifest,
)
from guia_scenario.report import GoalResult, Observed, build_report, passed
from guia_scenario.stack import run_manifest


def test_overrides_reach_the_right_services_and_the_viewer_goes_headless():
    base = load_manifest()
    m = apply_overrides(
        base,
        Overrides(
            map="maps/x/map.xml",
            tour="maps/x/tour.xml",
            seed=7,
            visitors=5,
            speedup=20.0,
            battery=0.3,
            start=(1.0, 2.0, 0.5),
            random_obstacles=0.1,
            sounds="maps/x/sounds.xml",
            settings=["base.battery_drain_per_m=0.01", 'brain.blocked_sound="x"'],
        ),
    )
    s = m["services"]
    assert s["map"]["params"]["map"] == s["base"]["params"]["map"] == "maps/x/map.xml"
    assert s["map"]["params"]["tour"] == "maps/x/tour.xml"
    assert s["sound"]["params"]["sounds"] == "maps/x/sounds.xml"
    bp = s["base"]["params"]
    assert (bp["seed"], bp["visitors"], bp["speedup"], bp["battery_initial_fraction"]) == (
        7,
        5,
        20.0,
        0.3,
    )
    assert (bp["start_x_m"], bp["start_y_m"], bp["start_yaw_rad"]) == (1.0, 2.0, 0.5)
    assert bp["random_obstacle_probability"] == 0.1 and bp["battery_drain_per_m"] == 0.01
    assert s["brain"]["params"]["blocked_sound"] == "x"
    assert "viewer" not in s
    assert "viewer" in base["services"]  # the input is untouched
    recorded = apply_overrides(base, Overrides(record="/tmp/r.rrd"))
    assert recorded["services"]["viewer"]["params"]["record"] == "/tmp/r.rrd"


def test_manifest_round_trips_through_toml():
    base = load_manifest()
    assert tomllib.loads(dumps(base)) == base


@pytest.mark.parametrize("bad", ["base.x", "x=1", ".x=1", "nosuch.x=1"])
def test_bad_set_is_a_clear_error(bad):
    with pytest.raises(ScenarioError, match="--set expects|no \\[services"):
        apply_overrides(load_manifest(), Overrides(settings=[bad]))


def test_run_manifest_is_isolated_and_loads_in_the_launcher(tmp_path):
    from guia_launcher.manifest import load

    m = run_manifest(load_manifest(), robot_id="scnx", endpoint="tcp/127.0.0.1:9", log_dir=tmp_path)
    assert m["robot_id"] == "scnx" and all(not s["restart"] for s in m["services"].values())
    assert "tcp/127.0.0.1:9" in (tmp_path / "zenoh.json5").read_text()
    (tmp_path / "m.toml").write_text(dumps(m))
    loaded = load(tmp_path / "m.toml", resolve=False)
    assert loaded.robot_id == "scnx" and set(loaded.services) == set(m["services"])


def test_default_start_is_the_first_goal_in_metres(tmp_path):
    (tmp_path / "map.xml").write_text('<mapa id="m" ancho="8000" alto="5000" pxcm="10"/>')
    (tmp_path / "tour.xml").write_text(
        '<guia id="t"><objetivo id="a" x="1500" y="2500"/><objetivo id="b" x="1" y="1"/></guia>'
    )
    assert first_goal_pose(str(tmp_path / "map.xml"), str(tmp_path / "tour.xml")) == (
        pytest.approx(1.5),
        pytest.approx(2.5),
        0.0,
    )


def test_malformed_tour_names_the_line(tmp_path):
    (tmp_path / "map.xml").write_text('<mapa id="m" pxcm="1"/>')
    (tmp_path / "tour.xml").write_text('<guia id="t">\n<objetivo id="a" x="1" y="1">\n</guia>')
    with pytest.raises(ScenarioError, match=r"tour.xml:3:\d+: malformed tour"):
        first_goal_pose(str(tmp_path / "map.xml"), str(tmp_path / "tour.xml"))
    (tmp_path / "empty.xml").write_text('<guia id="t"/>')
    with pytest.raises(ScenarioError, match="has no <objetivo>"):
        first_goal_pose(str(tmp_path / "map.xml"), str(tmp_path / "empty.xml"))


def test_report_has_exactly_the_issue_fields():
    o = Observed(
        completed=True,
        goals=[GoalResult("a", "skipped"), GoalResult("b", "reached", 10.0, 10.0, 3.2, 14.2)],
        collisions=0,
        min_clearance_m=0.31234,
        distance_m=12.5,
        sim_time_s=60.0,
        wall_time_s=5.0,
        incidents=[(3.0, "blocked", "brain: ...")],
        local_counters={1: (2, 1, 0), 2: (1, 0, 1)},
        map_safety_reductions=2,
        charges=1,
    )
    r = build_report(o)
    assert list(r) == [
        "completed",
        "goals",
        "collisions",
        "min_clearance_m",
        "distance_m",
        "sim_time_s",
        "wall_time_s",
        "incidents",
        "replans",
        "safety_reductions",
        "charges",
        "pose_error_p95_m",
        "pose_error_max_m",
        "localizer",
        "kidnap",
    ]
    assert list(r["goals"][0]) == [
        "id",
        "status",
        "arrived_s",
        "action_started_s",
        "action_s",
        "left_s",
    ]
    assert r["goals"][0]["arrived_s"] is None and r["goals"][1]["action_s"] == 3.2
    assert r["replans"] == {"global": 1, "local": 3} and r["safety_reductions"] == 3
    assert r["min_clearance_m"] == 0.312
    assert r["incidents"] == [{"t_s": 3.0, "kind": "blocked", "detail": "brain: ..."}]
    assert passed(r)
    assert not passed({**r, "collisions": 1}) and not passed({**r, "completed": False})
    assert build_report(Observed(min_clearance_m=math.inf))["min_clearance_m"] is None


def test_pose_error_compares_with_the_truth_at_the_same_time():
    from guia_scenario.report import pose_errors, truth_at

    truths = [(0.0, 0.0, 0.0), (0.4, 1.0, 0.0), (0.8, 2.0, 0.0), (5.0, 2.0, 0.0)]
    assert truth_at(truths, 0.2) == (0.5, 0.0)
    assert truth_at(truths, 3.0) is None, "a gap of 4 s between true poses is no truth"
    assert truth_at(truths, -1.0) is None and truth_at(truths, 6.0) is None
    estimates = [
        (0.2, 0.5, 0.1, "tracking"),  # 0.1 off
        (0.6, 1.5, 0.0, "odometry"),  # exact
        (0.7, 9.0, 9.0, "relocalizing"),  # not driven on: not counted
        (3.0, 2.0, 0.0, "tracking"),  # no truth then: not counted
    ]
    assert pose_errors(estimates, truths) == [pytest.approx(0.1), 0.0]
    o = Observed(truths=truths, estimates=estimates[:2])
    r = build_report(o)
    assert r["pose_error_max_m"] == 0.1 and r["pose_error_p95_m"] == 0.1


def test_kidnap_figures_time_the_detection_and_the_recovery():
    truths = [(t / 10, 0.0, 0.0) for t in range(100)]  # still at the origin, after the carry
    # Before: 5 m away, and still there for the first samples after the carry
    # was asked for (the simulator's next frame): the carry is not driving.
    truths[:23] = [(t / 10, -5.0, 0.0) for t in range(23)]
    o = Observed(
        truths=truths,
        estimates=[(2.5, -5.0, 0.0, "tracking")]  # still believes it is where it was
        + [(t / 10, 1.0, 1.0, "relocalizing") for t in range(30, 60)]
        + [(6.5, 0.3, 0.0, "tracking"), (7.0, 0.05, 0.0, "tracking")],
        localizer=[
            (0.0, "tracking", "start"),
            (3.0, "relocalizing", "lost"),
            (6.5, "tracking", "x"),
        ],
        kidnap=(2.0, (-5.0, 0.0), (0.0, 0.0)),
    )
    r = build_report(o)
    k = r["kidnap"]
    assert k["detected_after_s"] == 1.0
    assert k["found_after_s"] == 5.0, "found when within 0.15 m of the truth, not at 6.5 s"
    assert k["moved_while_lost_m"] == 0.0 and k["moved_before_detected_m"] == 0.0
    # The stretch from the carry until found is the kidnap's: not in the pose error.
    assert r["pose_error_max_m"] is None or r["pose_error_max_m"] <= 0.05


def test_takeover_measure():
    from guia_scenario.runner import measure_takeover

    times = [9.8, 9.9, 10.0, 10.1, 10.2, 10.3, 10.4, 10.5]
    speeds = [0.5, 0.5, 0.45, 0.2, 0.0, 0.0, 0.0]
    intervals = [(a, b, v) for a, b, v in zip(times, times[1:], speeds, strict=False)]
    t = measure_takeover(intervals, 10.0)
    assert t.speed_m_s == 0.5
    assert t.react_s == pytest.approx(0.1) and t.stop_s == pytest.approx(0.2)
    moving = measure_takeover([(9.9, 10.0, 0.5), (10.0, 10.1, 0.5), (10.1, 10.2, 0.5)], 10.0)
    assert moving.react_s is None and moving.stop_s is None


def test_emulated_pic_base_puts_the_robots_bridge_on_a_pty_with_the_line_faults(tmp_path):
    from guia_scenario.manifest import ROBOT_MANIFEST
    from guia_scenario.runner import ScenarioOptions, prepare

    options = ScenarioOptions(
        overrides=Overrides(speedup=3.0, visitors=0), base="emulated-pic", line_faults=(0.1, 0.03)
    )
    m = prepare(options, tmp_path)
    base, pic = m["services"]["base"], m["services"]["pic"]
    robot = load_manifest(ROBOT_MANIFEST)["services"]["base"]["params"]
    assert base["impl"] == "pic_bridge" and base["params"]["port"] == str(tmp_path / "pic-host")
    assert base["params"]["heartbeat_s"] == robot["heartbeat_s"]
    assert pic["impl"] == "emulated_pic" and pic["params"]["port"] == str(tmp_path / "pic-dev")
    assert (pic["params"]["corrupt"], pic["params"]["drop"]) == (0.1, 0.03)
    assert pic["params"]["speedup"] == 3.0 and pic["params"]["truth"] is True
    with pytest.raises(ScenarioError, match="--base: 'pic'"):
        prepare(ScenarioOptions(base="pic"), tmp_path)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--line-faults", "0.05"], "expected CORRUPT,DROP"),
        (["--base", "emulated-pic", "--line-faults", "0.05,2"], "DROP must be a fraction"),
        (["--line-faults", "0.05,0.02"], "--line-faults needs --base emulated-pic"),
    ],
)
def test_bad_line_faults_are_a_clear_error(argv, message, capsys):
    from guia_scenario.main import main

    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2 and message in capsys.readouterr().err
