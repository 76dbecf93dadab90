"""The root of every exception ``teleopit_envs`` defines: ``except TeleopitEnvsError`` catches any of them.

Each one also keeps its built-in base (``ValueError`` for refused input, ``FileNotFoundError`` for missing
data, ...), so an ``except ValueError`` written before the root existed still catches what it caught.
"""

from __future__ import annotations


class TeleopitEnvsError(Exception):
    """An error raised by ``teleopit_envs`` (subclasses also derive from the matching built-in exception)."""
