"""Configuration base: strict pydantic models, TOML loading, readable validation errors.

Every configuration model of soilpen derives from :class:`StrictModel`: unknown keys are
errors (a typo must never be silently ignored), instances are frozen (hashable, safe to share
between runs), NaN and infinity are rejected. TOML files are read with :func:`load_toml` and
checked with :func:`validate_model`, which turns pydantic's report into one
:class:`soilpen.errors.ConfigError` whose message names the file and the dotted key, e.g.::

    scenario.toml: soil.yield_curve.mu: Input should be greater than 0 (got -1.0)
    scenario.toml: unknown key 'soil.foo'
    scenario.toml: missing key 'projectile.diameter_m'
"""

from __future__ import annotations

import os
import re
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import pydantic
from pydantic import BaseModel, ConfigDict, model_serializer

from soilpen.errors import ConfigError

__all__ = ["StrictModel", "format_validation_error", "load_model", "load_toml",
           "validate_model"]

M = TypeVar("M", bound=BaseModel)

# tomllib (3.11) puts the position only into the message text: "... (at line 3, column 7)".
_TOML_POSITION = re.compile(r"\s*\(at line (\d+), column (\d+)\)\s*$")
_TOML_AT_END = re.compile(r"\s*\(at end of document\)\s*$")
# Longest input value quoted in a message; longer ones are cut.
_MAX_INPUT_REPR = 60


class StrictModel(BaseModel):
    """Base of all soilpen configuration models.

    ``extra="forbid"``: unknown keys are errors. ``frozen=True``: instances are immutable and
    hashable. ``allow_inf_nan=False``: a float field rejects NaN and +-inf unless the field
    itself says ``Field(allow_inf_nan=True)``. Fields must carry their unit in their name
    (``diameter_m``, ``velocity_m_s``). Declare sequences as tuples
    (``tuple[float, ...]``; TOML arrays are converted) so that instances stay hashable.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False,
                              validate_default=True)

    #: Fields added after results were cached whose default gives the earlier behaviour: a
    #: dump leaves them out while they hold that default, so that the input digests (run
    #: caches, results folders) of runs that do not use them stay what they were. Loading a
    #: dump without them gives the default back.
    omitted_at_default: ClassVar[tuple[str, ...]] = ()
    #: Options of an option in ``omitted_at_default`` that only act when it is on: left out
    #: (at their defaults) only while it is off, so that a run that uses the option has them
    #: all in its digest, and a later change of their defaults cannot reuse its cache.
    omitted_while_off: ClassVar[dict[str, tuple[str, ...]]] = {}

    @model_serializer(mode="wrap")
    def _omit_new_fields_at_default(self, handler: Any) -> Any:
        data = handler(self)
        if isinstance(data, dict):
            fields = type(self).model_fields
            for name in self.omitted_at_default:
                if name in data and getattr(self, name) == fields[name].default:
                    del data[name]
                    for sub in self.omitted_while_off.get(name, ()):
                        if sub in data and getattr(self, sub) == fields[sub].default:
                            del data[sub]
        return data


def load_toml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a TOML file into a dict.

    Parameters
    ----------
    path : path-like
        The file (UTF-8 TOML 1.0).

    Returns
    -------
    dict
        The parsed document.

    Raises
    ------
    ConfigError
        The file is missing, unreadable, not UTF-8, or not valid TOML; the message names the
        file and, for a syntax error, the line and column.
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"{p}: no such file") from None
    except IsADirectoryError:
        raise ConfigError(f"{p}: is a folder, not a TOML file") from None
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read: {exc.strerror or exc}") from exc
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise ConfigError(f"{p}: line {line}: not UTF-8 text") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        message = str(exc)
        found = _TOML_POSITION.search(message)
        if found:
            what = message[: found.start()]
            where = f"line {found.group(1)}, column {found.group(2)}"
        elif _TOML_AT_END.search(message):
            what = _TOML_AT_END.sub("", message)
            where = f"line {text.count(chr(10)) + 1} (end of file)"
        else:
            what, where = message, "syntax"
        raise ConfigError(f"{p}: {where}: {what}") from None


def _dotted_location(loc: Sequence[int | str], data: Any) -> str:
    """Turn a pydantic error location into the key path the user wrote.

    pydantic inserts steps that are not keys of the input: the tag of a discriminated union
    (``yield_curve.saturating.mu``) or a model name for a plain union. Walking the input
    alongside keeps only the steps that exist in it; the last step is always kept (it names
    a missing key, or a field validated by a model-level validator).
    """
    parts: list[str] = []
    node = data
    last = len(loc) - 1
    for i, step in enumerate(loc):
        if isinstance(node, Mapping) and isinstance(step, str) and step in node:
            parts.append(step)
            node = node[step]
        elif (isinstance(node, list | tuple) and isinstance(step, int)
              and -len(node) <= step < len(node)):
            parts.append(f"[{step}]")
            node = node[step]
        elif i == last:
            parts.append(f"[{step}]" if isinstance(step, int) else str(step))
        # else: a union tag or model name -- not part of what the user wrote
    return ".".join(parts).replace(".[", "[")


def _short_repr(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= _MAX_INPUT_REPR else text[: _MAX_INPUT_REPR - 3] + "..."


def format_validation_error(error: pydantic.ValidationError, data: Any, *,
                            source: str) -> list[str]:
    """One message per problem in ``error``: ``"<source>: <key.path>: <what is wrong>"``.

    Unknown keys read ``"<source>: unknown key 'a.b'"``, missing ones
    ``"<source>: missing key 'a.b'"``. A scalar input value is quoted at the end.
    """
    messages: list[str] = []
    for item in error.errors(include_url=False):
        where = _dotted_location(item.get("loc", ()), data)
        kind = item.get("type", "")
        if kind == "extra_forbidden":
            messages.append(f"{source}: unknown key '{where}'")
            continue
        if kind == "missing":
            messages.append(f"{source}: missing key '{where}'")
            continue
        text = str(item.get("msg", "invalid value"))
        # A ValueError (or ConfigError) raised in a validator arrives as "Value error, ...".
        text = re.sub(r"^(Value|Assertion) error, ", "", text)
        value = item.get("input")
        if isinstance(value, str | int | float | bool) and kind not in {"value_error"}:
            text = f"{text} (got {_short_repr(value)})"
        messages.append(f"{source}: {where}: {text}" if where else f"{source}: {text}")
    return messages


def validate_model(model_cls: type[M], data: Any, *, source: str) -> M:
    """Validate ``data`` (a dict, e.g. from :func:`load_toml`) as ``model_cls``.

    Parameters
    ----------
    model_cls : type of pydantic.BaseModel
        Usually a :class:`StrictModel` subclass.
    data : object
        The raw input.
    source : str
        What to name in messages: the file name, or ``"command line"``.

    Returns
    -------
    model_cls
        The validated, frozen instance.

    Raises
    ------
    ConfigError
        Every problem found, joined by ``"; "`` into one message (one line), each in the
        form ``"<source>: <key.path>: <what is wrong>"``.
    """
    try:
        return model_cls.model_validate(data)
    except pydantic.ValidationError as exc:
        raise ConfigError("; ".join(format_validation_error(exc, data, source=source))
                          ) from None


def load_model(model_cls: type[M], path: str | os.PathLike[str]) -> M:
    """:func:`load_toml` then :func:`validate_model` with the file name as source."""
    return validate_model(model_cls, load_toml(path), source=str(path))
