"""The screenshot helper waits for the recording and shows the time asked for."""

import numpy as np
import pytest
import rerun as rr
from guia_testing.system import skip_unless_missing
from guia_viewer.bridge import Bridge
from guia_viewer.map_fetch import fetch_map
from guia_viewer.screenshot import screenshot
from PIL import Image


def count(png, rgb, tol=40):
    """Pixels of colour `rgb` in the map view (the left 3/5 of the layout; the panels on
    the right have highlights of their own)."""
    pixels = np.asarray(Image.open(png).convert("RGB")).astype(int)
    pixels = pixels[:, : pixels.shape[1] * 3 // 5]
    return int((np.abs(pixels - np.array(rgb)).max(axis=2) < tol).sum())


def test_screenshot_of_a_recording_at_the_end_and_at_a_time(tmp_path, planta3, drive_robot):
    rrd = tmp_path / "planta3.rrd"
    rec = rr.RecordingStream("guia-test", recording_id="shot")
    rec.set_sinks(rr.FileSink(str(rrd)))
    bridge = Bridge(rec, robot_radius_m=0.2, sensor_radius_m=2.0, now_mesh_s=lambda: 0.0,
                    rates_hz={})  # fmt: skip
    bridge.log_map(fetch_map(planta3.query).entries)
    drive_robot(bridge, seconds=6.0)
    rec.flush()
    rec.disconnect()
    end, early = tmp_path / "end.png", tmp_path / "early.png"
    try:
        screenshot(rrd, end)
    except Exception as exc:  # no GPU adapter for a headless viewer on this machine
        skip_unless_missing("mesa-vulkan-drivers", f"headless Rerun viewer unavailable: {exc}")
    screenshot(rrd, early, time_s=0.001)
    # At the end the robot, the global path (green) and the followed part (blue) show;
    # before the robot's first pose, no robot and no followed part.
    assert count(end, (30, 90, 230)) > 1000
    assert count(end, (0, 90, 255), tol=25) > 200
    assert count(early, (30, 90, 230)) < count(end, (30, 90, 230)) / 10


def test_missing_recording_is_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="no recording at"):
        screenshot(tmp_path / "nope.rrd", tmp_path / "x.png")
