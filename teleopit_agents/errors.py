"""The root of every exception ``teleopit_agents`` defines: ``except TeleopitAgentsError`` catches any of them.

Each one also keeps its built-in base (``ValueError`` for a refused policy file or resume, ...), so an
``except ValueError`` written before the root existed still catches what it caught. Override errors of
``teleopit train field=value`` are ``teleopit_envs.overrides.OverrideError`` (the grammar lives there).
"""

from __future__ import annotations


class TeleopitAgentsError(Exception):
    """An error raised by ``teleopit_agents`` (subclasses also derive from the matching built-in exception)."""
