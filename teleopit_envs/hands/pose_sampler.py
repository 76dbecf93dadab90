"""Random smooth human hand motion for training a learned retargeter (synthetic, no recording).

A pose is a parameter vector of the procedural hand (:func:`~teleopit_envs.hands.synthetic.hand_pose`)
plus what that hand keeps fixed: per-finger flexion (MCP, PIP, DIP), thumb opposition and flexion, a
pinch weight and finger (the thumb tip drawn onto that fingertip), per-finger splay about the MCP, a
hand scale and the thumb's depth under the palm. Keyposes are drawn at random (fingers correlated through one overall curl), motion
interpolates their parameters with a smoothstep over 6-40 frames, and every frame gets keypoint noise.
"""

from __future__ import annotations

import numpy as np

from teleopit_envs.hands.keypoints import KEYPOINT_INDEX
from teleopit_envs.hands.synthetic import hand_pose

FINGERS = ("index", "middle", "ring", "little")
# parameter vector: 12 finger flexions, opposition, thumb flexion, pinch weight, 4 splays, scale,
# thumb palm-depth factor (the thumb's z, out of the palm plane, scaled: the procedural thumb sits deeper
# under the palm than a real one)
N_PARAMS = 12 + 2 + 1 + 4 + 1 + 1


def random_params(rng: np.random.Generator) -> np.ndarray:
    """One keypose's parameters (pinch finger drawn separately)."""
    curl = rng.uniform(0.0, 1.0) ** 1.5
    p = np.empty(N_PARAMS)
    for i in range(4):
        mcp = np.clip(1.4 * curl + rng.normal(0.0, 0.3), -0.2, 1.6)
        pip = np.clip(1.6 * curl + rng.normal(0.0, 0.3), 0.0, 1.8)
        dip = np.clip(0.65 * pip + rng.normal(0.0, 0.15), 0.0, 1.2)
        p[3 * i : 3 * i + 3] = mcp, pip, dip
    p[12] = np.clip(rng.uniform(-0.1, 1.0) + 0.3 * curl, 0.0, 1.0)  # opposition
    p[13] = rng.uniform(0.0, 0.8)  # thumb flexion
    p[14] = rng.uniform(0.6, 1.0) if rng.random() < 0.3 else 0.0  # pinch weight
    p[15:19] = rng.normal(0.0, 0.08, 4)  # splay offsets (rad)
    p[19] = rng.uniform(0.9, 1.25)  # scale
    p[20] = rng.uniform(0.2, 1.0)  # thumb depth
    return p


def pose_from_params(p: np.ndarray, pinch_finger: str = "index") -> np.ndarray:
    """Keypoints ``(21, 3)`` (wrist frame of the procedural hand, metres) of a parameter vector."""
    flex = {f: tuple(p[3 * i : 3 * i + 3]) for i, f in enumerate(FINGERS)}
    kp = hand_pose(flex, float(p[12]), float(p[13]))
    for i, f in enumerate(FINGERS):
        idx = [KEYPOINT_INDEX[f"{f}_{j}"] for j in ("mcp", "pip", "dip", "tip")]
        c, s = np.cos(p[15 + i]), np.sin(p[15 + i])
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        kp[idx] = kp[idx[0]] + (kp[idx] - kp[idx[0]]) @ rot.T
    kp[1:5, 2] *= p[20]
    w = float(p[14])
    if w > 0.0:  # draw the thumb tip (and IP half as far) onto the pinch finger's tip
        tip = kp[KEYPOINT_INDEX[f"{pinch_finger}_tip"]] + np.array([0.0, 0.0, -0.004])
        t, ip = KEYPOINT_INDEX["thumb_tip"], KEYPOINT_INDEX["thumb_ip"]
        kp[ip] += 0.5 * w * (tip - kp[t])
        kp[t] += w * (tip - kp[t])
    return kp * p[19]


def random_motion(num_frames: int, rng: np.random.Generator, noise_m: float = 0.0015) -> np.ndarray:
    """``(num_frames, 21, 3)`` of smooth motion through random keyposes, with keypoint noise."""
    frames: list[np.ndarray] = []
    a, fa = random_params(rng), str(rng.choice(FINGERS))
    while len(frames) < num_frames:
        b, fb = random_params(rng), str(rng.choice(FINGERS))
        n = int(rng.integers(6, 41))
        for k in range(n):
            s = (k + 1) / n
            s = s * s * (3.0 - 2.0 * s)
            p = (1.0 - s) * a + s * b
            if a[14] > 0 and b[14] > 0 and fa != fb:  # a pinch moving to another finger: release midway
                p[14] *= abs(1.0 - 2.0 * s)
            finger = fa if (b[14] == 0 or (a[14] > 0 and s < 0.5)) else fb
            frames.append(pose_from_params(p, finger))
        a, fa = b, fb
    kp = np.array(frames[:num_frames])
    return kp + rng.normal(0.0, noise_m, kp.shape)
