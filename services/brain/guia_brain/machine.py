"""The brain's table-driven state machine (seed chapter 4 §2.3.1, Fig 17/18).

A machine is a set of named states. Each state has an action (run on entry)
and a table of transitions: transition name -> (next state, transition
action). A transition without a next state is internal: its action runs and
the state stays (no re-entry). A transition whose next state is the current
one leaves and re-enters it (the entry action runs again).

The machine is read from a TOML file, so behaviour changes without code (the
seed's "future work", §3.5.1):

```toml
initial = "idle"

[states.idle]
action = "idle"
transitions.start_guide = { next = "guide", action = "load_tour" }
transitions.set_pose = { action = "set_pose" }
```

Actions and transition names are checked against the vocabulary the brain
implements; states must all be reachable from the initial one. Pure: no
transport, no clock.
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

# The brain's action table: names a machine file may use (seed "tabla de acciones").
NO_ACTION = "none"


class MachineError(ValueError):
    """A machine file that cannot be used; the message names file, line, state and field."""


@dataclass(frozen=True)
class Transition:
    name: str
    next_state: str | None
    action: str


@dataclass(frozen=True)
class State:
    name: str
    action: str
    transitions: dict[str, Transition] = field(default_factory=dict)
    description: str = ""


@dataclass(frozen=True)
class Step:
    """What firing a transition did: the actions to run, in order."""

    transition: str
    from_state: str
    to_state: str
    transition_action: str
    # The entry action of the state entered, or None for an internal transition.
    entry_action: str | None

    @property
    def changed(self) -> bool:
        return self.entry_action is not None


class Machine:
    """A validated machine and its current state."""

    def __init__(self, states: dict[str, State], initial: str, source: str = "<machine>"):
        self.states = states
        self.initial = initial
        self.source = source
        self.current = initial

    def accepts(self, transition: str) -> bool:
        return transition in self.states[self.current].transitions

    def accepted(self) -> list[str]:
        return sorted(self.states[self.current].transitions)

    def fire(self, transition: str) -> Step | None:
        """Take `transition` from the current state; None when the state does not accept it."""
        table = self.states[self.current].transitions
        t = table.get(transition)
        if t is None:
            return None
        from_state = self.current
        if t.next_state is None:
            return Step(transition, from_state, from_state, t.action, None)
        self.current = t.next_state
        return Step(
            transition, from_state, t.next_state, t.action, self.states[t.next_state].action
        )

    def reset(self) -> str:
        self.current = self.initial
        return self.states[self.initial].action


def _line_in_state(text: str, state: str, key: str | None) -> int | None:
    """1-based line of `key = ...` inside state `state`'s tables (or of its
    header when `key` is None), for error messages."""
    lines = text.splitlines()
    header = re.compile(rf"^\s*\[states\.{re.escape(state)}(\.transitions)?\]")
    start = next((i for i, line in enumerate(lines) if header.search(line)), None)
    if start is None:
        return None
    if key is None:
        return start + 1
    key_re = re.compile(rf"^\s*(transitions\.)?{re.escape(key)}\s*=")
    for i in range(start + 1, len(lines)):
        line = lines[i]
        if line.lstrip().startswith("[") and not header.search(line):
            break
        if key_re.search(line):
            return i + 1
    return start + 1


def _where(
    source: str, text: str, state: str, transition: str | None = None, field: str = ""
) -> str:
    line = _line_in_state(text, state, transition or field or None)
    at = f"{source}:{line}" if line else source
    if transition is None:
        return f"{at}: state '{state}'"
    return f"{at}: state '{state}', transition '{transition}'"


def parse_machine(
    text: str,
    *,
    actions: Iterable[str],
    transitions: Iterable[str],
    source: str = "<machine>",
) -> Machine:
    """Parse and validate a machine from TOML text.

    `actions` and `transitions` are the names the brain implements; anything
    else is refused with the file, line, state and field that name it.
    """
    known_actions = set(actions) | {NO_ACTION}
    known_transitions = set(transitions)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise MachineError(f"{source}: not valid TOML: {err}") from err
    initial = doc.get("initial")
    raw_states = doc.get("states")
    if not isinstance(raw_states, dict) or not raw_states:
        raise MachineError(f"{source}: no [states.<name>] tables")
    if not isinstance(initial, str):
        raise MachineError(f'{source}: missing `initial = "<state>"`')
    if initial not in raw_states:
        raise MachineError(f"{source}: initial state '{initial}' is not defined")
    unknown_top = set(doc) - {"initial", "states", "description"}
    if unknown_top:
        raise MachineError(f"{source}: unknown top-level key(s) {sorted(unknown_top)}")

    states: dict[str, State] = {}
    for name, raw in raw_states.items():
        where = _where(source, text, name)
        if not isinstance(raw, dict):
            raise MachineError(f"{where}: must be a table")
        extra = set(raw) - {"action", "transitions", "description"}
        if extra:
            raise MachineError(f"{where}: unknown field(s) {sorted(extra)}")
        action = raw.get("action")
        if not isinstance(action, str):
            raise MachineError(f"{where}: missing field 'action'")
        if action not in known_actions:
            known = ", ".join(sorted(known_actions))
            at = _where(source, text, name, field="action")
            raise MachineError(f"{at}: unknown action '{action}' (known: {known})")
        table: dict[str, Transition] = {}
        raw_transitions = raw.get("transitions", {})
        if not isinstance(raw_transitions, dict):
            raise MachineError(f"{where}: 'transitions' must be a table")
        for t_name, t_raw in raw_transitions.items():
            t_where = _where(source, text, name, t_name)
            if t_name not in known_transitions:
                raise MachineError(
                    f"{t_where}: unknown transition (known: {', '.join(sorted(known_transitions))})"
                )
            if isinstance(t_raw, str):
                t_raw = {"next": t_raw}
            if not isinstance(t_raw, dict):
                raise MachineError(f"{t_where}: must be a state name or {{ next, action }}")
            t_extra = set(t_raw) - {"next", "action"}
            if t_extra:
                raise MachineError(f"{t_where}: unknown field(s) {sorted(t_extra)}")
            next_state = t_raw.get("next")
            if next_state is not None and next_state not in raw_states:
                raise MachineError(f"{t_where}: unknown next state '{next_state}'")
            t_action = t_raw.get("action", NO_ACTION)
            if t_action not in known_actions:
                raise MachineError(f"{t_where}: unknown action '{t_action}'")
            table[t_name] = Transition(t_name, next_state, t_action)
        states[name] = State(name, action, table, str(raw.get("description", "")))

    reached = {initial}
    frontier = [initial]
    while frontier:
        for t in states[frontier.pop()].transitions.values():
            if t.next_state is not None and t.next_state not in reached:
                reached.add(t.next_state)
                frontier.append(t.next_state)
    for name in states:
        if name not in reached:
            raise MachineError(
                f"{_where(source, text, name)}: unreachable from the initial state '{initial}'"
            )
    return Machine(states, initial, source)


def load_machine(
    path: str | Path, *, actions: Iterable[str], transitions: Iterable[str]
) -> Machine:
    """Read and validate a machine file (see `parse_machine`)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as err:
        raise MachineError(f"{p}: cannot read the machine file: {err.strerror}") from err
    return parse_machine(text, actions=actions, transitions=transitions, source=str(p))


DEFAULT_MACHINE = Path(__file__).with_name("machine.toml")
