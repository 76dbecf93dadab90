"""Operating modes and how the operator switches them (controller buttons, keyboard).

* ``STANDING`` - the policy tracks the default pose where the robot stands.
* ``MOCAP`` - the policy tracks the operator; armed from STANDING only, and only with a fresh reference.
* ``ARMS`` - waist and arms from the operator, legs and root on the standing pose (seated operators);
  same arming rule.
* ``PAUSE`` - the reference freezes (the policy keeps balancing); resuming re-anchors.
* ``DAMPING`` - Kp = 0, damping only. Entered on request, by the safety checks or a critical failure;
  left only to STANDING (with a new Kp ramp).

Controller mapping (rising edges): right primary (A) MOCAP / resume, right secondary (B) PAUSE,
left primary (X) ARMS, left secondary (Y) STANDING, either menu button DAMPING. Keyboard: ``m`` ``a``
``p`` ``s`` ``d`` (and ``q`` quits).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from enum import Enum


class Mode(Enum):
    STANDING = "STANDING"
    MOCAP = "MOCAP"
    ARMS = "ARMS"
    PAUSE = "PAUSE"
    DAMPING = "DAMPING"


KEYS: dict[str, Mode] = {"m": Mode.MOCAP, "a": Mode.ARMS, "p": Mode.PAUSE, "s": Mode.STANDING, "d": Mode.DAMPING}


@dataclass(frozen=True)
class ModeState:
    """The mode, and for ``PAUSE`` the mode it paused (a resume must go back to it)."""

    mode: Mode
    paused_from: Mode | None = None


class Signal(Enum):
    """What happens to the mode besides an operator's request."""

    STALE = "STALE"  # the reference has been stale past the hold time (MOCAP/ARMS fall back to STANDING)
    FAULT = "FAULT"  # a safety trip, a stale robot state, a critical failure: DAMPING at once


ModeEvent = Mode | Signal
"""An event of :func:`transition`: a request for a mode (buttons, keys, auto-MOCAP), or a :class:`Signal`."""


@dataclass(frozen=True)
class Transition:
    """The outcome of one event: the next state and, when the event was refused, why (``""``: not refused)."""

    state: ModeState
    refused: str = ""


def transition(state: ModeState, event: ModeEvent, fresh: bool) -> Transition:
    """The mode rules (module docstring) as one pure function; ``fresh``: the reference is fresh now.

    * ``FAULT``: DAMPING from any mode.
    * ``STALE``: MOCAP or ARMS -> STANDING; ignored elsewhere.
    * A request for the current mode: no change, not a refusal.
    * From DAMPING only STANDING.
    * MOCAP/ARMS: armed from STANDING, or resumed from a PAUSE of that same mode; either needs a fresh reference.
    * PAUSE: only MOCAP or ARMS pauses (remembered as ``paused_from``).
    * STANDING and DAMPING: from anywhere.
    """
    cur = state.mode
    if event is Signal.FAULT:
        return Transition(state if cur == Mode.DAMPING else ModeState(Mode.DAMPING))
    if event is Signal.STALE:
        return Transition(ModeState(Mode.STANDING) if cur in (Mode.MOCAP, Mode.ARMS) else state)
    target = event
    if target == cur:
        return Transition(state)
    if cur == Mode.DAMPING and target != Mode.STANDING:
        return Transition(state, "from DAMPING only STANDING")
    if target in (Mode.MOCAP, Mode.ARMS):
        if cur == Mode.PAUSE:
            if state.paused_from != target:
                return Transition(state, f"resume goes back to {state.paused_from}")
        elif cur != Mode.STANDING:
            return Transition(state, "armed from STANDING only")
        if not fresh:
            return Transition(state, "reference not fresh")
    if target == Mode.PAUSE:
        if cur not in (Mode.MOCAP, Mode.ARMS):
            return Transition(state, "nothing to pause")
        return Transition(ModeState(Mode.PAUSE, paused_from=cur))
    return Transition(ModeState(target))


class Entry(Enum):
    """What the control loop does on entering a mode (:func:`entry_actions`)."""

    REANCHOR = "reanchor"  # the reference filters restart; MOCAP/ARMS re-take the alignment from the robot
    STAND_HERE = "stand_here"  # the standing pose is taken where the robot stands now
    RESET_POLICY = "reset_policy"  # the policy's history restarts, and the auto-MOCAP clock with it
    FREEZE = "freeze"  # the reference freezes at its last pose


def entry_actions(old: Mode, new: Mode) -> frozenset[Entry]:
    """The entry actions of a change ``old -> new``."""
    out = {Entry.REANCHOR}
    if new in (Mode.STANDING, Mode.ARMS):
        out.add(Entry.STAND_HERE)
    if new == Mode.STANDING and old == Mode.DAMPING:
        out.add(Entry.RESET_POLICY)
    if new == Mode.PAUSE:
        out.add(Entry.FREEZE)
    return frozenset(out)


class Track(Enum):
    """What one control tick sends in a mode (:func:`track`)."""

    DAMP = "damp"  # the default pose, flagged DAMPING (the link damps)
    HOLD = "hold"  # the reference is stale: hold the last command sent
    OPERATOR = "operator"  # the operator's whole body
    ARMS = "arms"  # the operator's waist and arms, legs and root on the standing pose
    FROZEN = "frozen"  # the pose frozen at the pause
    STANDING = "standing"  # the standing pose


def track(mode: Mode, fresh: bool) -> Track:
    """What the control loop tracks in ``mode`` with a fresh or stale reference."""
    if mode == Mode.DAMPING:
        return Track.DAMP
    if mode in (Mode.MOCAP, Mode.ARMS):
        if not fresh:
            return Track.HOLD
        return Track.OPERATOR if mode == Mode.MOCAP else Track.ARMS
    return Track.FROZEN if mode == Mode.PAUSE else Track.STANDING


class ModeMachine:
    """Thread-safe mode state driven by :func:`transition`.

    Requests and signals are queued by any thread (:meth:`request`, :meth:`signal`); the control loop
    applies them (:meth:`apply`), so entry actions run on one thread. :meth:`force_damping` (a
    ``FAULT``) takes effect at once. Changes are reported as ``mode`` events, refusals as ``mode_refused``.
    """

    def __init__(self, events=None) -> None:
        self._lock = threading.Lock()
        self.state = ModeState(Mode.STANDING)
        self._queue: list[tuple[ModeEvent, str]] = []
        self.events = events
        self.changes = 0

    @property
    def mode(self) -> Mode:
        return self.state.mode

    @property
    def paused_from(self) -> Mode | None:
        return self.state.paused_from

    def request(self, mode: Mode, why: str = "") -> None:
        with self._lock:
            self._queue.append((mode, why))

    def signal(self, signal: Signal, why: str = "") -> None:
        with self._lock:
            self._queue.append((signal, why))

    def force_damping(self, why: str) -> None:
        with self._lock:
            self._step(Signal.FAULT, why, fresh=False)

    def _step(self, event: ModeEvent, why: str, fresh: bool) -> tuple[Mode, Mode] | None:
        """Apply one event (lock held); the change made, if any."""
        old = self.state.mode
        t = transition(self.state, event, fresh)
        if t.refused:
            if self.events is not None:
                self.events.emit("mode_refused", f"{event.value}: {t.refused}")
            return None
        self.state = t.state
        if t.state.mode == old:
            return None
        self.changes += 1
        if self.events is not None:
            self.events.emit("mode", f"{old.value} -> {t.state.mode.value}" + (f" ({why})" if why else ""))
        return old, t.state.mode

    def apply(self, fresh: bool) -> list[tuple[Mode, Mode]]:
        """Apply queued requests and signals in order; returns the transitions made ``(old, new)``."""
        with self._lock:
            queue, self._queue = self._queue, []
            return [change for event, why in queue if (change := self._step(event, why, fresh)) is not None]


class ButtonMapper:
    """Controller buttons -> mode requests on rising edges."""

    def __init__(self) -> None:
        self._prev: dict[str, bool] = {}

    def update(self, frame) -> list[Mode]:
        out: list[Mode] = []
        pairs = (
            ("r_primary", frame.right_controller, "primary_button", Mode.MOCAP),
            ("r_secondary", frame.right_controller, "secondary_button", Mode.PAUSE),
            ("l_primary", frame.left_controller, "primary_button", Mode.ARMS),
            ("l_secondary", frame.left_controller, "secondary_button", Mode.STANDING),
            ("r_menu", frame.right_controller, "menu_button", Mode.DAMPING),
            ("l_menu", frame.left_controller, "menu_button", Mode.DAMPING),
        )
        for key, ctrl, attr, mode in pairs:
            pressed = bool(getattr(ctrl, attr, False)) if ctrl is not None else False
            if pressed and not self._prev.get(key, False):
                out.append(mode)
            self._prev[key] = pressed
        return out
