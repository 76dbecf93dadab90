"""A hand that goes inactive holds its last command, then eases to the open pose (hand-computed values)."""

from __future__ import annotations

import numpy as np

from teleopit_teleop.runtime.hand_process import HandRelax, pack_hands
from teleopit_teleop.xr_frame import XRFrame


def test_hold_then_linear_ease_to_open_per_hand():
    relax = HandRelax(np.zeros(4), hold_s=0.5, relax_s=1.0)
    q = np.array([1.0, 2.0, 3.0, 4.0])
    both = np.array([True, True])
    left_out = np.array([False, True])
    np.testing.assert_array_equal(relax.step(q.copy(), both, 10.0), q)  # active: untouched
    np.testing.assert_array_equal(relax.step(q.copy(), left_out, 10.0), q)  # inactive since t = 10: held
    np.testing.assert_array_equal(relax.step(q.copy(), left_out, 10.5), q)  # still held at hold_s
    np.testing.assert_allclose(relax.step(q.copy(), left_out, 11.0), [0.5, 1.0, 3.0, 4.0])  # halfway open
    np.testing.assert_allclose(relax.step(q.copy(), left_out, 12.0), [0.0, 0.0, 3.0, 4.0])  # open
    np.testing.assert_array_equal(relax.step(q.copy(), both, 12.1), q)  # tracked again: the retargeter's output
    np.testing.assert_array_equal(relax.step(q.copy(), left_out, 13.0), q)  # a new hold starts


def test_absent_hands_pack_as_inactive():
    row = pack_hands(XRFrame(timestamp_ns=0))
    assert row.shape == (158,) and not row.any()
