"""The mode logic as pure functions, against tables written by hand: every (state, event, freshness) triple,
every entry (old, new) pair, every (mode, freshness) tracking choice."""

import itertools

import pytest

from teleopit_teleop.runtime.modes import (
    Entry,
    Mode,
    ModeMachine,
    ModeState,
    Signal,
    Track,
    entry_actions,
    track,
    transition,
)
from teleopit_teleop.runtime.workers import EventLog

S, M, A, P, D = Mode.STANDING, Mode.MOCAP, Mode.ARMS, Mode.PAUSE, Mode.DAMPING
ST, PM, PA, SM, SA, DD = ModeState(S), ModeState(P, M), ModeState(P, A), ModeState(M), ModeState(A), ModeState(D)
STALE, FAULT = Signal.STALE, Signal.FAULT
NOT_FRESH, ARMED_FROM, RESUME, NOTHING, DAMPED = (
    "reference not fresh",
    "armed from STANDING only",
    "resume goes back to",
    "nothing to pause",
    "from DAMPING only STANDING",
)

# state -> event -> (outcome with a fresh reference, outcome with a stale one); outcome: (next state, refusal)
TABLE = {
    ST: {
        S: ((ST, ""), (ST, "")),
        M: ((SM, ""), (ST, NOT_FRESH)),
        A: ((SA, ""), (ST, NOT_FRESH)),
        P: ((ST, NOTHING), (ST, NOTHING)),
        D: ((DD, ""), (DD, "")),
        STALE: ((ST, ""), (ST, "")),
        FAULT: ((DD, ""), (DD, "")),
    },
    SM: {
        S: ((ST, ""), (ST, "")),
        M: ((SM, ""), (SM, "")),
        A: ((SM, ARMED_FROM), (SM, ARMED_FROM)),
        P: ((PM, ""), (PM, "")),
        D: ((DD, ""), (DD, "")),
        STALE: ((ST, ""), (ST, "")),
        FAULT: ((DD, ""), (DD, "")),
    },
    SA: {
        S: ((ST, ""), (ST, "")),
        M: ((SA, ARMED_FROM), (SA, ARMED_FROM)),
        A: ((SA, ""), (SA, "")),
        P: ((PA, ""), (PA, "")),
        D: ((DD, ""), (DD, "")),
        STALE: ((ST, ""), (ST, "")),
        FAULT: ((DD, ""), (DD, "")),
    },
    PM: {
        S: ((ST, ""), (ST, "")),
        M: ((SM, ""), (PM, NOT_FRESH)),
        A: ((PM, RESUME), (PM, RESUME)),
        P: ((PM, ""), (PM, "")),
        D: ((DD, ""), (DD, "")),
        STALE: ((PM, ""), (PM, "")),
        FAULT: ((DD, ""), (DD, "")),
    },
    PA: {
        S: ((ST, ""), (ST, "")),
        M: ((PA, RESUME), (PA, RESUME)),
        A: ((SA, ""), (PA, NOT_FRESH)),
        P: ((PA, ""), (PA, "")),
        D: ((DD, ""), (DD, "")),
        STALE: ((PA, ""), (PA, "")),
        FAULT: ((DD, ""), (DD, "")),
    },
    DD: {
        S: ((ST, ""), (ST, "")),
        M: ((DD, DAMPED), (DD, DAMPED)),
        A: ((DD, DAMPED), (DD, DAMPED)),
        P: ((DD, DAMPED), (DD, DAMPED)),
        D: ((DD, ""), (DD, "")),
        STALE: ((DD, ""), (DD, "")),
        FAULT: ((DD, ""), (DD, "")),
    },
}
EVENTS = [*Mode, *Signal]
CASES = [(state, event, fresh) for state in TABLE for event in EVENTS for fresh in (True, False)]


def test_the_table_covers_every_state_and_event():
    reachable = {ModeState(m) for m in Mode if m != P} | {PM, PA}
    assert set(TABLE) == reachable and all(set(row) == set(EVENTS) for row in TABLE.values())
    assert len(CASES) == 6 * 7 * 2


@pytest.mark.parametrize(("state", "event", "fresh"), CASES, ids=lambda v: getattr(v, "value", str(v)))
def test_transition(state, event, fresh):
    want_state, want_refused = TABLE[state][event][0 if fresh else 1]
    t = transition(state, event, fresh)
    assert t.state == want_state
    if want_refused:
        assert t.refused.startswith(want_refused)
    else:
        assert t.refused == ""


# (old, new) -> entry actions; every change that can happen (and some that cannot) is listed
R, H, RP, F = Entry.REANCHOR, Entry.STAND_HERE, Entry.RESET_POLICY, Entry.FREEZE
ENTRY = {
    (D, S): {R, H, RP},
    (M, S): {R, H},
    (A, S): {R, H},
    (P, S): {R, H},
    (S, M): {R},
    (P, M): {R},
    (D, M): {R},
    (A, M): {R},
    (S, A): {R, H},
    (P, A): {R, H},
    (D, A): {R, H},
    (M, A): {R, H},
    (M, P): {R, F},
    (A, P): {R, F},
    (S, P): {R, F},
    (D, P): {R, F},
    (S, D): {R},
    (M, D): {R},
    (A, D): {R},
    (P, D): {R},
}


def test_entry_actions_of_every_change():
    assert set(ENTRY) == {(o, n) for o, n in itertools.product(Mode, Mode) if o != n}
    for (old, new), want in ENTRY.items():
        assert entry_actions(old, new) == want, (old, new)


TRACK = {
    (S, True): Track.STANDING,
    (S, False): Track.STANDING,
    (M, True): Track.OPERATOR,
    (M, False): Track.HOLD,
    (A, True): Track.ARMS,
    (A, False): Track.HOLD,
    (P, True): Track.FROZEN,
    (P, False): Track.FROZEN,
    (D, True): Track.DAMP,
    (D, False): Track.DAMP,
}


def test_what_each_mode_tracks():
    assert set(TRACK) == set(itertools.product(Mode, (True, False)))
    for (mode, fresh), want in TRACK.items():
        assert track(mode, fresh) == want, (mode, fresh)


def test_machine_applies_queued_events_in_order_and_reports_them():
    ev = EventLog()
    mm = ModeMachine(ev)
    mm.request(M, "auto")
    mm.request(P, "button")
    mm.signal(STALE, "reference stale")  # ignored in PAUSE
    mm.request(A, "key")  # refused: the resume goes back to MOCAP
    assert mm.apply(fresh=True) == [(S, M), (M, P)]
    assert mm.state == PM and mm.paused_from == M
    assert [(k, d) for _, k, d in ev.events] == [
        ("mode", "STANDING -> MOCAP (auto)"),
        ("mode", "MOCAP -> PAUSE (button)"),
        ("mode_refused", "ARMS: resume goes back to Mode.MOCAP"),
    ]
    mm.force_damping("fall")  # at once, without apply
    assert mm.mode == D and mm.changes == 3
    mm.force_damping("again")  # already damping: nothing reported
    mm.signal(STALE)
    assert mm.apply(fresh=True) == [] and mm.mode == D and len(ev.events) == 4
