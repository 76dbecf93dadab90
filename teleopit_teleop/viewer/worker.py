"""What the runtime's ``viewer`` worker does: feed the viewer process, given what it needs explicitly.

:class:`ViewerWorker` holds the :class:`~teleopit_teleop.viewer.process.ViewerProcess`; the runtime runs
its :meth:`~ViewerWorker.tick` on a non-critical worker at ``TeleopConfig.viewer_hz`` with
:meth:`~ViewerWorker.setup` on every (re)start. A tick copies the newest robot measurement and
reference row into the viewer's shared memory (never blocking: latest-only channels) and raises when
the viewer process has exited or stopped beating its heartbeat
(:func:`~teleopit_teleop.runtime.heartbeat.check_child`, as the hands and camera workers: a child silent
for 3 s is reported ``child_stalled`` and killed), so the supervisor reports ``worker_failed`` and
restarts it (setup starts a new process) after its back-off. When the viewer is ready its URL goes to stderr and into
``/events`` (``viewer_ready``), again after each restart.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

import numpy as np

from teleopit_teleop.channels import LatestChannel
from teleopit_teleop.runtime.heartbeat import check_child
from teleopit_teleop.viewer.process import ViewerProcess, robot_row


class ViewerWorker:
    """The viewer process and the worker's setup and tick (module docstring).

    Args:
        viewer: The viewer process (started by :meth:`setup` when not alive).
        robot_state: The robot link's measurements.
        reference: The reference row now (``None``: none yet).
        emit: ``emit(kind, detail)`` of the runtime's event log.
    """

    def __init__(self, viewer: ViewerProcess, robot_state: LatestChannel, reference: Callable[[], np.ndarray | None],
                 emit: Callable[[str, str], None]) -> None:  # fmt: skip
        self.viewer, self.robot_state, self.reference, self.emit = viewer, robot_state, reference, emit
        self._announced = 0  # the viewer start whose URL was announced

    def setup(self) -> None:
        if not self.viewer.alive:
            self.viewer.start()

    def tick(self) -> None:
        viewer = self.viewer
        check_child("viewer", viewer.process, viewer.heartbeat, self.emit)  # exited or stalled (then killed): raises
        meas = self.robot_state.latest()
        if meas is not None:
            viewer.publish_robot(robot_row(meas.value))
        viewer.publish_reference(self.reference())
        if self._announced != viewer.starts and viewer.ready():
            self._announced = viewer.starts
            where = viewer.web_url or "a MuJoCo window"
            print(f"teleop: viewer ({viewer.kind}) at {where}", file=sys.stderr, flush=True)
            self.emit("viewer_ready", where)
