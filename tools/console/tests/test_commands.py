"""Words to brain.v1.Command, and the errors that name the bad word."""

import math

import pytest
from guia.base.v1 import base_pb2
from guia.brain.v1 import brain_pb2
from guia_console.commands import MOVES, CommandError, describe, parse_command


def test_modes():
    assert parse_command(["user"]).set_mode.mode == brain_pb2.MODE_USER
    assert parse_command(["auto"]).set_mode.mode == brain_pb2.MODE_AUTOMATIC


def test_pose_in_degrees_becomes_radians_in_the_map_frame():
    cmd = parse_command(["pose", "1.5", "-2", "90"])
    p = cmd.set_pose.pose
    assert (p.x_m, p.y_m, p.frame) == (1.5, -2.0, "map")
    assert p.yaw_rad == pytest.approx(math.pi / 2)
    assert parse_command(["pose", "0", "0"]).set_pose.pose.yaw_rad == 0.0


def test_guide_presentation_goto_stop():
    assert parse_command(["guide"]).WhichOneof("command") == "start_guide"
    assert parse_command(["guide", "maps/t.xml"]).start_guide.tour_path == "maps/t.xml"
    assert parse_command(["presentation", "demo"]).start_presentation.name == "demo"
    goto = parse_command(["goto", "3", "2"]).navigate_to
    assert (goto.goal.x_m, goto.goal.y_m, goto.use_map) == (3.0, 2.0, True)
    assert parse_command(["goto", "3", "2", "--no-map"]).navigate_to.use_map is False
    assert parse_command(["stop"]).stop.reason == "console"


def test_every_move_has_a_word():
    assert len(MOVES) == 9  # stop and the eight moves of the seed console
    assert set(MOVES.values()) == set(range(1, 10))
    cmd = parse_command(["teleop", "spin-left", "0.5"])
    assert cmd.teleop.move == base_pb2.TELEOP_MOVE_SPIN_LEFT
    assert cmd.teleop.speed_fraction == 0.5


@pytest.mark.parametrize(
    ("words", "message"),
    [
        ([], "no command given"),
        (["fly"], "unknown command 'fly'"),
        (["pose", "1"], "'pose' takes 2 to 3 argument"),
        (["pose", "one", "2"], "X must be a number, got 'one'"),
        (["pose", "1", "nan"], "Y must be finite"),
        (["teleop", "jump"], "unknown move 'jump'"),
        (["teleop", "forward", "2"], r"SPEED_FRACTION must be in \[0, 1\]"),
        (["goto", "1", "2", "--fast"], "unknown option '--fast'"),
        (["user", "now"], "'user' takes 0 argument"),
    ],
)
def test_bad_words_are_named(words, message):
    with pytest.raises(CommandError, match=message):
        parse_command(words)


def test_describe():
    assert describe(parse_command(["teleop", "back-left"])) == "teleop back-left"
    assert describe(parse_command(["pose", "1", "2", "45"])) == "pose 1.00 2.00 45°"
    assert describe(parse_command(["auto"])) == "mode automatic"


def test_relocalize_is_a_brain_command_without_arguments():
    cmd = parse_command(["relocalize"])
    assert cmd.WhichOneof("command") == "relocalize"
    assert describe(cmd) == "relocalize"
    with pytest.raises(CommandError, match="'relocalize' takes 0 argument"):
        parse_command(["relocalize", "now"])
