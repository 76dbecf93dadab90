"""The viewer child's status vector, shared by both viewers (meshcat and MuJoCo) and the parent.

The child writes it into float64 shared memory (:class:`~teleopit_teleop.shm_channel.ShmLatestArray`);
:class:`~teleopit_teleop.viewer.process.ViewerProcess` reads it. Times are ``time.monotonic()``
(system-wide) and ``time.process_time()`` (the child's CPU seconds).
"""

from __future__ import annotations

import time

import numpy as np

#: The child's status vector (float64 shared memory), by field; times are ``time.monotonic()`` (system-wide).
STATUS_FIELDS = ("state", "zmq_port", "web_port", "updates", "skipped", "clients", "load_s", "commands",
                 "cpu_ready_s", "cpu_s", "t_ready", "t_last")  # fmt: skip
S = {name: i for i, name in enumerate(STATUS_FIELDS)}
STATUS_DIM = len(STATUS_FIELDS)
STARTING, READY, FAILED = 0.0, 1.0, -1.0
#: Exit code of a child whose model does not fit the rows it was given.
EXIT_BAD_ROWS = 3


def mark_ready(status: np.ndarray, load_s: float, zmq_port: int = 0, web_port: int = 0, commands: int = 0) -> None:
    """Fill ``status`` for a child that has just become ready."""
    status[:] = 0.0
    now, cpu = time.monotonic(), time.process_time()
    for name, value in (("state", READY), ("zmq_port", zmq_port), ("web_port", web_port), ("load_s", load_s),
                        ("commands", commands), ("cpu_ready_s", cpu), ("cpu_s", cpu), ("t_ready", now), ("t_last", now)):  # fmt: skip
        status[S[name]] = value


def mark_update(status: np.ndarray, clients: int, commands: int) -> None:
    """Count one drawing update in ``status``."""
    status[S["updates"]] += 1
    status[S["clients"]], status[S["commands"]] = clients, commands
    status[S["cpu_s"]], status[S["t_last"]] = time.process_time(), time.monotonic()
