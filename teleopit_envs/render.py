"""Offscreen rendering of a G1 simulation, optionally beside a translucent reference ghost.

Headless machines need ``MUJOCO_GL=egl`` set before mujoco's renderer is imported
(:func:`ensure_headless_gl` does that when no display is present).
"""

from __future__ import annotations

import os

import numpy as np


def ensure_headless_gl() -> None:
    """Select EGL (Mesa) when there is no display and the user chose nothing (``osmesa`` fails here)."""
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "egl"
    if os.environ.get("MUJOCO_GL") == "egl":
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")


class SceneRenderer:
    """Render a model's data (and a kinematic ghost of the reference) to RGB arrays.

    Args:
        model: the simulated model.
        width, height: image size (pixels).
        ghost_model: a model of the same robot whose ``qpos`` is set to the reference; drawn translucent.
    """

    def __init__(self, model, width: int = 480, height: int = 360, ghost_model=None, ghost_alpha: float = 0.3):
        ensure_headless_gl()
        import mujoco

        self._mj = mujoco
        self.model = model
        self.renderer = mujoco.Renderer(model, height=height, width=width)
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.distance, self.camera.azimuth, self.camera.elevation = 3.2, 135.0, -15.0
        self.ghost_model = ghost_model
        self.ghost_data = mujoco.MjData(ghost_model) if ghost_model is not None else None
        self.ghost_alpha = ghost_alpha
        self._opt = mujoco.MjvOption()
        self._pert = mujoco.MjvPerturb()

    def render(self, data, ghost_qpos=None, lookat=None):
        """(H, W, 3) uint8 image; the camera follows ``lookat`` (default: the root body)."""
        mj = self._mj
        self.camera.lookat[:] = lookat if lookat is not None else data.xpos[1] * np.array([1, 1, 0]) + np.array([0, 0, 0.8])
        self.renderer.update_scene(data, camera=self.camera)
        if self.ghost_data is not None and ghost_qpos is not None:
            self.ghost_data.qpos[:] = ghost_qpos
            mj.mj_kinematics(self.ghost_model, self.ghost_data)
            scn = self.renderer.scene
            start = scn.ngeom
            mj.mjv_addGeoms(self.ghost_model, self.ghost_data, self._opt, self._pert, mj.mjtCatBit.mjCAT_DYNAMIC, scn)
            for i in range(start, scn.ngeom):
                scn.geoms[i].rgba[:3] = (0.3, 0.6, 1.0)
                scn.geoms[i].rgba[3] = self.ghost_alpha
        return self.renderer.render().copy()

    def close(self) -> None:
        self.renderer.close()


def label(image, text: str):
    """Draw ``text`` in the top-left corner of ``image`` (uses Pillow)."""
    from PIL import Image, ImageDraw

    img = Image.fromarray(image)
    draw = ImageDraw.Draw(img)
    draw.rectangle([0, 0, 8 + 7 * len(text), 20], fill=(0, 0, 0))
    draw.text((4, 4), text, fill=(255, 255, 255))
    return np.asarray(img)
