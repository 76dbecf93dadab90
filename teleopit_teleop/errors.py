"""The root of every exception ``teleopit_teleop`` defines: ``except TeleopitTeleopError`` catches any of them.

Each one also keeps its built-in base (``ValueError`` for refused input, ``RuntimeError`` for a failed
device or worker, ...), so an ``except ValueError`` written before the root existed still catches what it caught.
Errors of the layers below keep their own roots (``teleopit_envs.errors.TeleopitEnvsError``, e.g. a
``TrackingError`` from ``teleopit_envs.xr``).
"""

from __future__ import annotations


class TeleopitTeleopError(Exception):
    """An error raised by ``teleopit_teleop`` (subclasses also derive from the matching built-in exception)."""
