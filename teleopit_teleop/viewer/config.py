"""The viewer's settings (:class:`ViewerConfig`), in a module of their own.

The settings travel to the viewer child (spawned); unpickling them there imports only this module, so the MuJoCo
window's child chooses its GL backend before anything imports ``mujoco``
(:func:`~teleopit_teleop.viewer.mujoco_viewer.mujoco_viewer_main`).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ViewerConfig:
    """meshcat viewer settings.

    Attributes:
        rate_hz: Update rate of the drawing (transforms sent at most this often).
        zmq_port, web_port: Where meshcat's free-port search starts (``None``: 6000 and 7000).
        tol: A body transform entry must change by more than this to be sent again.
        mesh_cell_m: Meshes are simplified for the browser by vertex clustering at this cell size
            (:func:`~teleopit_teleop.viewer.geometry.cluster_mesh`; 0: full resolution, 12.8 MB of scene
            for the G1 with two L6 hands instead of 2.6 MB at 3 mm).
    """

    rate_hz: float = 30.0
    zmq_port: int | None = None
    web_port: int | None = None
    tol: float = 1e-4
    mesh_cell_m: float = 0.003

    def __post_init__(self) -> None:
        if not 0 < self.rate_hz <= 240:
            raise ValueError(f"ViewerConfig.rate_hz must be in (0, 240], got {self.rate_hz}")
        for name in ("zmq_port", "web_port"):
            port = getattr(self, name)
            if port is not None and not 1024 <= port <= 65000:
                raise ValueError(f"ViewerConfig.{name} must be in [1024, 65000], got {port}")
        if not 0 <= self.mesh_cell_m <= 0.05:
            raise ValueError(f"ViewerConfig.mesh_cell_m must be in [0, 0.05], got {self.mesh_cell_m}")
