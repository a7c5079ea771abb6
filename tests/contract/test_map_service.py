"""guia-map as a black box: map and tour files in, every representation out (services/map/README.md)."""

import math
import shutil
import time

from guia.base.v1.base_pb2 import SensedObstacle
from guia.common.v1.common_pb2 import Incident, Point2
from guia.map.v1 import map_pb2 as pm
from guia_testing.mesh import wait_until

PLANTA3 = "--map=maps/planta3/map.xml"
MUSEO = ["--map=maps/museo/map.xml", "--tour=maps/museo/tour.xml"]


def cells(grid):
    return [grid.cells[r * grid.width : (r + 1) * grid.width] for r in range(grid.height)]


def test_obstacles_and_info_in_metres(service, probe):
    service("guia-map", PLANTA3)
    reply = probe.query_until("map/obstacles", pm.ObstaclesRequest(), pm.ObstaclesReply)
    assert not reply.error.code
    assert (reply.info.id, reply.info.width_m, reply.info.height_m) == ("planta3", 6.0, 2.0)
    assert len(reply.obstacles) == 1 and reply.obstacles[0].kind == pm.OBSTACLE_KIND_STATIC
    xs = sorted({round(p.x_m, 6) for p in reply.obstacles[0].polygon.points})
    ys = sorted({round(p.y_m, 6) for p in reply.obstacles[0].polygon.points})
    assert (xs, ys) == ([0.8, 5.2], [0.5, 1.5])


def test_inflated_polygons_are_conservative_and_carry_the_safety_state(service, probe):
    service("guia-map", *MUSEO, "--min-safety-m=0.05")
    obstacles = probe.query_until("map/obstacles", pm.ObstaclesRequest(), pm.ObstaclesReply)
    reply = probe.query("map/inflated", pm.InflatedRequest(), pm.InflatedReply)
    assert (reply.radius_m, reply.safety_m) == (0.2, 0.6)  # zero fields: the service's values
    assert reply.safety.min_safety_m == 0.05 and reply.safety.global_safety_m == 0.6
    exhibits = {o.polygon.id for o in obstacles.obstacles if o.kind == pm.OBSTACLE_KIND_EXHIBIT}
    assert len(exhibits) >= 10 and exhibits <= {p.id for p in reply.polygons}
    xs = [p.x_m for p in reply.free_bounds.points]
    assert abs(min(xs) - 1.0) < 1e-5  # wall band 0.2 m + radius 0.2 m + safety 0.6 m

    def inside(pt, poly):
        n = len(poly)
        return all(
            (poly[(i + 1) % n].x_m - poly[i].x_m) * (pt[1] - poly[i].y_m)
            - (poly[(i + 1) % n].y_m - poly[i].y_m) * (pt[0] - poly[i].x_m)
            >= -1e-9
            for i in range(n)
        )

    # Every point 0.8 m from an exhibit's corner, in every direction, is inside one of its pieces.
    for o in obstacles.obstacles:
        if o.kind != pm.OBSTACLE_KIND_EXHIBIT:
            continue
        pieces = [p.points for p in reply.polygons if p.id == o.polygon.id]
        for v in o.polygon.points:
            for k in range(64):
                a = 2 * math.pi * k / 64
                pt = (v.x_m + 0.8 * math.cos(a), v.y_m + 0.8 * math.sin(a))
                assert any(inside(pt, q) for q in pieces), (o.polygon.id, pt)


def test_grid_whole_and_window(service, probe):
    service("guia-map", PLANTA3, "--safety-m=0.1")
    whole = probe.query_until("map/grid", pm.GridRequest(whole=True), pm.GridReply).grid
    assert (whole.width, whole.height, whole.cell_m, whole.frame) == (60, 20, 0.1, "map")
    rows = cells(whole)
    assert rows[10][30] == pm.CELL_VALUE_OBSTACLE  # the table
    assert rows[3][30] == pm.CELL_VALUE_SAFETY  # 15 cm below it: within 0.2 + 0.1
    assert rows[10][4] == pm.CELL_VALUE_FREE  # the left pocket's middle
    window = probe.query(
        "map/grid", pm.GridRequest(center=Point2(x_m=5.6, y_m=1.0), half_size_m=0.5), pm.GridReply
    ).grid
    assert (window.width, window.height) == (10, 10)
    assert abs(window.origin_x_m - 5.1) < 1e-9 and abs(window.origin_y_m - 0.5) < 1e-9
    bad = probe.query("map/grid", pm.GridRequest(half_size_m=1.0), pm.GridReply)
    assert bad.error.code == 102 and "center" in bad.error.reason
    huge = probe.query("map/grid", pm.GridRequest(whole=True, cell_m=0.0005), pm.GridReply)
    assert huge.error.code in (102, 104)


def test_tour_is_reread_on_every_request(service, probe, tmp_path):
    tour = tmp_path / "tour.xml"
    shutil.copy("maps/museo/tour.xml", tour)
    service("guia-map", "--map=maps/museo/map.xml", f"--tour={tour}")
    reply = probe.query_until("map/tour", pm.TourRequest(), pm.TourReply)
    assert not reply.error.code
    goals = reply.tour.goals
    assert len(goals) >= 6 and goals[0].id == "bienvenida"
    assert all(g.sound_id == g.id for g in goals)
    assert (goals[0].position.x_m, goals[0].position.y_m) == (2.5, 15.0)  # cm in the file
    text = tour.read_text().replace('x="250" y="1500"', 'x="300" y="1500"')
    tour.write_text(text)
    again = probe.query("map/tour", pm.TourRequest(), pm.TourReply)
    assert again.tour.goals[0].position.x_m == 3.0
    # A goal inside an exhibit case: an error naming the file, line and element.
    tour.write_text(text.replace('x="300" y="1500"', 'x="160" y="130"'))
    broken = probe.query("map/tour", pm.TourRequest(), pm.TourReply)
    assert broken.error.code == 101
    assert "tour.xml:5: <objetivo>" in broken.error.reason and "abaco" in broken.error.reason


def test_safety_requests_change_publish_and_clamp(service, probe):
    service("guia-map", PLANTA3, "--min-safety-m=0.04")
    changed = probe.collect("map/changed", pm.MapChanged)
    states = probe.collect("map/safety_state", pm.SafetyState)
    g = pm.SAFETY_SCOPE_GLOBAL
    half = probe.query_until(
        "map/safety",
        pm.SafetyRequest(scope=g, change=pm.SAFETY_CHANGE_REDUCE, percent=50),
        pm.SafetyState,
    )
    assert abs(half.global_safety_m - 0.30) < 1e-12 and half.local_safety_m == 0.6
    assert states.wait().global_safety_m == half.global_safety_m
    assert changed.wait().reason == "global_safety"
    up = probe.query(
        "map/safety",
        pm.SafetyRequest(scope=pm.SAFETY_SCOPE_LOCAL, change=pm.SAFETY_CHANGE_INCREASE, percent=10),
        pm.SafetyState,
    )
    assert abs(up.local_safety_m - 0.66) < 1e-12
    for _ in range(4):
        last = probe.query(
            "map/safety",
            pm.SafetyRequest(scope=g, change=pm.SAFETY_CHANGE_REDUCE, percent=75),
            pm.SafetyState,
        )
    assert last.global_safety_m == 0.04 and last.clamped
    bad = probe.query(
        "map/safety",
        pm.SafetyRequest(scope=g, change=pm.SAFETY_CHANGE_REDUCE, percent=30),
        pm.SafetyState,
    )
    assert bad.error.code == 102 and "30" in bad.error.reason
    unspecified = probe.query(
        "map/safety", pm.SafetyRequest(change=pm.SAFETY_CHANGE_RESTORE), pm.SafetyState
    )
    assert unspecified.error.code == 102 and "scope" in unspecified.error.reason
    restored = probe.query(
        "map/safety", pm.SafetyRequest(scope=g, change=pm.SAFETY_CHANGE_RESTORE), pm.SafetyState
    )
    assert restored.global_safety_m == 0.6
    inflated = probe.query("map/inflated", pm.InflatedRequest(), pm.InflatedReply)
    assert inflated.safety_m == 0.6 and inflated.info.version > 1


def test_requests_refused_when_not_accepted(service, probe):
    service("guia-map", PLANTA3, "--accept-requests=false")
    r = probe.query_until(
        "map/safety",
        pm.SafetyRequest(scope=pm.SAFETY_SCOPE_GLOBAL, change=pm.SAFETY_CHANGE_REDUCE, percent=20),
        pm.SafetyState,
    )
    assert r.error.code == 103 and r.global_safety_m == 0.6


def test_local_obstacles_are_kept_then_forgotten(service, probe):
    service("guia-map", PLANTA3, "--forget-cycles=3", "--local-safety-m=0.1")
    probe.query_until("map/obstacles", pm.ObstaclesRequest(), pm.ObstaclesReply)
    changed = probe.collect("map/changed", pm.MapChanged)
    seen = pm.LocalObstacles(
        obstacles=[SensedObstacle(center=Point2(x_m=5.6, y_m=1.0), radius_m=0.1)]
    )
    probe.publish("map/local_obstacles", seen)
    assert changed.wait().reason == "local_obstacles"
    local = probe.query("map/obstacles", pm.ObstaclesRequest(include_local=True), pm.ObstaclesReply)
    assert [o.kind for o in local.obstacles].count(pm.OBSTACLE_KIND_LOCAL) == 1
    assert (
        len(probe.query("map/obstacles", pm.ObstaclesRequest(), pm.ObstaclesReply).obstacles) == 1
    )
    window = probe.query(
        "map/grid", pm.GridRequest(center=Point2(x_m=5.6, y_m=1.0), half_size_m=0.5), pm.GridReply
    ).grid
    assert cells(window)[5][5] == pm.CELL_VALUE_LOCAL_OBSTACLE
    for _ in range(2):
        probe.publish("map/local_obstacles", pm.LocalObstacles())
    time.sleep(0.3)
    still = probe.query("map/obstacles", pm.ObstaclesRequest(include_local=True), pm.ObstaclesReply)
    assert len(still.obstacles) == 2, "two unseen cycles of three: still kept"
    probe.publish("map/local_obstacles", pm.LocalObstacles())
    changed.wait(after=1)
    gone = probe.query("map/obstacles", pm.ObstaclesRequest(include_local=True), pm.ObstaclesReply)
    assert len(gone.obstacles) == 1


def test_refuses_to_start_on_the_unfixed_fig37_map(service, probe):
    svc = service("guia-map", "--map=maps/mapaEjemplo/map_fig37_original.xml", wait_alive=False)
    assert wait_until(lambda: not svc.running, 20.0)
    assert svc.proc.returncode != 0
    log = svc.log_text()
    assert "map_fig37_original.xml:44" in log and "</obstaculos>" in log, log


def test_broken_reload_keeps_the_old_map(service, probe, tmp_path):
    path = tmp_path / "map.xml"
    shutil.copy("maps/planta3/map.xml", path)
    service("guia-map", f"--map={path}", "--reload-check-s=0.1")
    probe.query_until("map/obstacles", pm.ObstaclesRequest(), pm.ObstaclesReply)
    incidents = probe.collect("incidents", Incident)
    changed = probe.collect("map/changed", pm.MapChanged)
    good = path.read_text()
    time.sleep(0.05)
    path.write_text(good.replace('<punto x="800" y="1500" />', ""))  # a 3-point table: still fine
    assert changed.wait(timeout_s=5.0).reason == "reload"
    path.write_text(good.replace("</obstaculo>", ""))
    incident = incidents.wait(lambda i: i.kind == "map_reload_failed", timeout_s=5.0)
    assert "map.xml" in incident.detail and incident.error.code == 101
    reply = probe.query("map/obstacles", pm.ObstaclesRequest(), pm.ObstaclesReply)
    assert len(reply.obstacles) == 1 and len(reply.obstacles[0].polygon.points) == 3


def test_glass_cases_and_beacons_are_served(service, probe):
    """maps/museo/map_beacons.xml: the museum's three glass cases and six beacons, metres."""
    service("guia-map", "--map=maps/museo/map_beacons.xml", "--tour=maps/museo/tour.xml")
    reply = probe.query_until("map/obstacles", pm.ObstaclesRequest(), pm.ObstaclesReply)
    assert not reply.error.code
    glass = sorted(o.polygon.id for o in reply.obstacles if o.glass)
    assert glass == ["altair_8800", "ibm_pc", "maquina_diferencial"]
    beacons = {b.id: (b.position.x_m, b.position.y_m) for b in reply.beacons}
    assert beacons["b1"] == (0.3, 0.3) and beacons["b3"] == (29.7, 19.7)
    assert len(beacons) == 6
    # Glass is for the sensors only: the inflation keeps clear of a glass case as before.
    inflated = probe.query("map/inflated", pm.InflatedRequest(), pm.InflatedReply)
    assert any(p.id == "ibm_pc" for p in inflated.polygons)


def test_the_default_museum_map_has_glass_cases_and_no_beacons(service, probe):
    service("guia-map", *MUSEO)
    reply = probe.query_until("map/obstacles", pm.ObstaclesRequest(), pm.ObstaclesReply)
    assert sum(o.glass for o in reply.obstacles) == 3
    assert not reply.beacons


def test_a_reload_with_a_bad_beacon_keeps_the_old_map_whole(service, probe, tmp_path):
    path = tmp_path / "map.xml"
    shutil.copy("maps/museo/map_beacons.xml", path)
    service("guia-map", f"--map={path}", "--reload-check-s=0.1")
    probe.query_until("map/obstacles", pm.ObstaclesRequest(), pm.ObstaclesReply)
    incidents = probe.collect("incidents", Incident)
    good = path.read_text()
    time.sleep(0.05)
    # Unglaze a case and put a beacon inside univac: nothing of it may apply.
    bad = good.replace('id="ibm_pc" vidrio="true"', 'id="ibm_pc" vidrio="no"').replace(
        '<baliza id="b6" x="1230" y="970"/>', '<baliza id="b6" x="2100" y="450"/>'
    )
    path.write_text(bad)
    incident = incidents.wait(lambda i: i.kind == "map_reload_failed", timeout_s=5.0)
    assert 'beacon "b6"' in incident.detail and 'inside exhibit "univac"' in incident.detail
    reply = probe.query("map/obstacles", pm.ObstaclesRequest(), pm.ObstaclesReply)
    assert sorted(o.polygon.id for o in reply.obstacles if o.glass) == [
        "altair_8800",
        "ibm_pc",
        "maquina_diferencial",
    ]
    assert {b.id: (b.position.x_m, b.position.y_m) for b in reply.beacons}["b6"] == (12.3, 9.7)


def test_a_restarted_map_service_announces_the_map_with_a_newer_version(service, probe):
    """Started (or restarted by the launcher), it says so on map/changed: the
    planners, the localizer and the viewer fetch the map again, and a version
    from before the restart is never taken for the new one."""
    changed = probe.collect("map/changed", pm.MapChanged)
    first = service("guia-map", PLANTA3)
    one = changed.wait(lambda m: m.reason == "reload", timeout_s=5)
    # A safety change bumps the version; the restart's must still be newer.
    probe.query(
        "map/safety",
        pm.SafetyRequest(scope=pm.SAFETY_SCOPE_GLOBAL, change=pm.SAFETY_CHANGE_REDUCE, percent=20),
        pm.SafetyState,
    )
    bumped = changed.wait(lambda m: m.info.version > one.info.version, timeout_s=5)
    first.stop()
    changed.clear()
    service("guia-map", PLANTA3)
    again = changed.wait(lambda m: m.reason == "reload", timeout_s=5)
    assert again.info.version > bumped.info.version
    assert again.safety.global_safety_m > bumped.safety.global_safety_m  # the file's again
