"""The one override grammar of the frozen-dataclass configs (the training presets, the tracking env's ``G1TrackCfg``).

A *key* names a field, nested fields joined by ``.`` (``ppo.lr``, ``rewards.survival``); ``__`` means the
same as ``.`` (``rewards__survival``): the spelling a keyword argument allows, as in
``gym.make("Teleopit/G1Track-v0", rewards__clip_min=0.0)`` and in ``TrainCfg.env_overrides`` as
checkpoints store it. A value comes in one of two forms:

* typed, ``{key: value}`` (:func:`apply_overrides`; ``G1TrackCfg.replace(**overrides)``): used as given;
* text, ``"key=text"`` (:func:`apply_text_overrides`; ``teleopit train ppo.lr=3e-4 num_envs=64``), parsed
  against the field's current value (:func:`parse_value`).

A key naming no field raises :class:`OverrideError` (both a ``TypeError``, as an unknown keyword argument
is, and a ``ValueError``, as a bad command-line value is) naming the valid fields.
"""

from __future__ import annotations

import ast
import dataclasses
from collections.abc import Iterable, Mapping
from typing import Any

from teleopit_envs.errors import TeleopitEnvsError


class OverrideError(TeleopitEnvsError, TypeError, ValueError):
    """An override was refused: a key naming no field, or text without ``=``; the message names the valid fields."""


def split_key(key: str) -> list[str]:
    """``"a.b__c"`` -> ``["a", "b", "c"]`` (``__`` is ``.``)."""
    return key.replace("__", ".").split(".")


def _check_field(cfg: Any, name: str) -> None:
    names = {f.name for f in dataclasses.fields(cfg)}
    if name not in names:
        raise OverrideError(f"{type(cfg).__name__} has no field {name!r}; fields: {', '.join(sorted(names))}")


def apply_overrides(cfg: Any, overrides: Mapping[str, Any]) -> Any:
    """A copy of ``cfg`` with (possibly nested) fields replaced by the typed ``overrides`` ``{key: value}``.

    The keys naming one sub-config are applied to it together, after a whole-field value of it if one is
    given too (``{"rewards": r, "rewards.survival": 1.0}``: ``r`` with ``survival = 1.0``).
    """
    top: dict[str, Any] = {}
    nested: dict[str, dict[str, Any]] = {}
    for key, value in overrides.items():
        head, _, rest = key.replace("__", ".").partition(".")
        _check_field(cfg, head)
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            top[head] = value
    for head, sub in nested.items():
        top[head] = apply_overrides(top.get(head, getattr(cfg, head)), sub)
    return dataclasses.replace(cfg, **top)


def parse_value(text: str, current: Any) -> Any:
    """The value of command-line ``text`` for a field whose current value is ``current``.

    A string field keeps the text; a field now ``None`` takes a Python literal where the text is one, else the
    text; ``none`` (any case) is ``None`` for both. A tuple field takes a literal sequence (``(1, 2)``,
    ``[1, 2]``); any other field ``type(current)(literal)`` (``3e-4``, ``True``, ``64``).
    """
    if isinstance(current, str) or current is None:
        if text.lower() == "none":
            return None
        try:
            return ast.literal_eval(text) if current is None else text
        except (ValueError, SyntaxError):
            return text
    return type(current)(ast.literal_eval(text)) if not isinstance(current, tuple) else tuple(ast.literal_eval(text))


def current_value(cfg: Any, key: str) -> Any:
    """The value of field ``key`` in ``cfg`` (an unknown field raises :class:`OverrideError`)."""
    value = cfg
    for name in split_key(key):
        _check_field(value, name)
        value = getattr(value, name)
    return value


def apply_text_overrides(cfg: Any, pairs: Iterable[str]) -> Any:
    """``cfg`` with each ``"key=text"`` of ``pairs`` applied in turn (a later pair sees the earlier ones)."""
    for pair in pairs:
        if "=" not in pair:
            raise OverrideError(f"override {pair!r} must look like field=value (e.g. ppo.lr=3e-4)")
        key, text = pair.split("=", 1)
        cfg = apply_overrides(cfg, {key: parse_value(text, current_value(cfg, key))})
    return cfg
