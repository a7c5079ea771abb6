"""The table-driven machine: loading, validation errors, transition semantics."""

import pytest
from guia_brain.core import TRANSITIONS, Brain
from guia_brain.machine import DEFAULT_MACHINE, MachineError, load_machine, parse_machine

ACTIONS = Brain.action_names()


def parse(text: str):
    return parse_machine(text, actions=ACTIONS, transitions=TRANSITIONS, source="m.toml")


def test_default_machine_has_the_seed_states_plus_blocked_charging_lost_error():
    m = load_machine(DEFAULT_MACHINE, actions=ACTIONS, transitions=TRANSITIONS)
    assert set(m.states) == {
        "idle",
        "user",
        "guide",
        "navigate_with_map",
        "free_navigation",
        "presentation",
        "blocked",
        "charging",
        "lost",
        "error",
    }
    assert m.current == "idle"


def test_fire_changes_state_and_names_actions():
    m = parse(
        """
initial = "idle"
[states.idle]
action = "idle"
transitions.user_mode = { next = "user", action = "preempt" }
transitions.set_pose = { action = "set_pose" }
[states.user]
action = "enter_user"
transitions.auto_mode = "idle"
transitions.user_mode = { next = "user" }
"""
    )
    step = m.fire("set_pose")
    assert step is not None and not step.changed and m.current == "idle"
    assert step.transition_action == "set_pose" and step.entry_action is None
    step = m.fire("user_mode")
    assert step is not None and step.changed
    assert (step.from_state, step.to_state) == ("idle", "user")
    assert (step.transition_action, step.entry_action) == ("preempt", "enter_user")
    # A transition to the same state re-enters it.
    step = m.fire("user_mode")
    assert step is not None and step.entry_action == "enter_user"
    assert m.fire("start_guide") is None  # not accepted in user
    assert m.fire("auto_mode").to_state == "idle"


def test_unknown_next_state_names_file_line_state_and_transition():
    text = """initial = "idle"
[states.idle]
action = "idle"
transitions.start_guide = { next = "gide" }
"""
    with pytest.raises(MachineError) as err:
        parse(text)
    msg = str(err.value)
    assert "m.toml:4" in msg and "state 'idle'" in msg and "'start_guide'" in msg
    assert "unknown next state 'gide'" in msg


def test_unknown_action_is_refused():
    with pytest.raises(MachineError, match=r"m.toml:3: state 'idle': unknown action 'dance'"):
        parse('initial = "idle"\n[states.idle]\naction = "dance"\n')
    with pytest.raises(MachineError, match=r"unknown action 'fly'"):
        parse(
            'initial = "idle"\n[states.idle]\naction = "idle"\n'
            'transitions.stop = { action = "fly" }\n'
        )


def test_unknown_transition_is_refused():
    with pytest.raises(MachineError, match=r"transition 'jump': unknown transition"):
        parse('initial = "idle"\n[states.idle]\naction = "idle"\ntransitions.jump = "idle"\n')


def test_unreachable_state_is_refused():
    text = """initial = "idle"
[states.idle]
action = "idle"
transitions.user_mode = "user"
[states.user]
action = "enter_user"
transitions.auto_mode = "idle"
[states.charging]
action = "go_charge"
transitions.charged = "idle"
"""
    with pytest.raises(MachineError, match=r"m.toml:8: state 'charging': unreachable"):
        parse(text)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("initial = \n", "not valid TOML"),
        ('initial = "idle"\n', r"no \[states.<name>\] tables"),
        ('initial = "x"\n[states.idle]\naction = "idle"\n', "initial state 'x' is not defined"),
        ('[states.idle]\naction = "idle"\n', "missing `initial"),
        ('initial = "idle"\n[states.idle]\n', "missing field 'action'"),
        ('initial = "idle"\n[states.idle]\naction = "idle"\ncolour = 1\n', "unknown field"),
        ('initial = "idle"\nfoo = 1\n[states.idle]\naction = "idle"\n', "unknown top-level"),
    ],
)
def test_malformed_machines_get_clear_errors(text, message):
    with pytest.raises(MachineError, match=message):
        parse(text)


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(MachineError, match="cannot read the machine file"):
        load_machine(tmp_path / "nope.toml", actions=ACTIONS, transitions=TRANSITIONS)
