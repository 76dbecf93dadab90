"""The XR headset's conventions, shared by the environments and the live teleop runtime.

* :mod:`.skeleton` - joint layouts: 24 SMPL-order body joints, 26 OpenXR hand joints.
* :mod:`.tracking` - the headset's ``Tracking`` payload parsed into typed Unity-space values (and encoded back).
* :mod:`.unity` - Unity (Y up, x-y-z-w) -> project (Z up, w-x-y-z) conversion, done once here.
* :mod:`.frame` - :class:`~.frame.XRFrame`: one operator sample in the project frame.

They live here, below :mod:`teleopit_teleop` (which re-exports them at their former paths), because the
body retargeter (:mod:`teleopit_envs.body.pico`) and the hand recordings reader
(:mod:`teleopit_envs.hands.recordings`) read the same data.
"""
