"""Leaves from the explorer's requests, and back to leaf files.

A request names its leaf as ``"preset": NAME`` or ``"leaf": {"model": ..., key:
value, ...}`` with the keys of a leaf file (the model's parameter table,
``phyllo._phyllo.parameters(model)``, plus its non-numeric keys); the core
validates every value and its ``ValueError`` is the answer. :func:`leaf_toml` writes
the leaf file that ``phyllo spectrum --leaf`` reads back to the same leaf.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import tempfile
from collections.abc import Mapping
from typing import Any

import phyllo
from phyllo import _phyllo
from phyllo._errors import bad_input

#: The leaf files' keys that are not numbers, which the parameter tables leave out:
#: the choices of each string key and the boolean keys, per model. The tests check
#: that the core accepts every choice and refuses anything else.
CHOICES: dict[str, dict[str, list[str]]] = {
    "abm97": {"chlorophyll_sac": ["npsg", "prospect"]},
    "abm97-reduced": {"chlorophyll_sac": ["npsg", "prospect"]},
    "abmb": {},
    "abmu": {},
}
FLAGS: dict[str, list[str]] = {
    "abm97": [],
    "abm97-reduced": [],
    "abmb": ["sieve"],
    "abmu": ["sieve"],
}

#: Longest echo of a user's text in a message (the core's rule).
_ECHO = 80


def echo(value: Any) -> str:
    """A value as messages show it: JSON, one line, at most 80 characters."""
    try:
        text = json.dumps(value, allow_nan=True)
    except (TypeError, ValueError):
        text = repr(value)
    text = " ".join(text.split())
    return text if len(text) <= _ECHO else text[: _ECHO - 3] + "..."


def _models_text() -> str:
    return ", ".join(_phyllo.MODELS)


def leaf_from_request(body: Mapping[str, Any]) -> phyllo.Leaf:
    """The leaf of a request: exactly one of ``"preset"`` and ``"leaf"``."""
    has_preset, has_leaf = "preset" in body, "leaf" in body
    if has_preset == has_leaf:
        raise bad_input(
            'invalid request: give the leaf as exactly one of "preset" (a name) '
            'and "leaf" (an object of leaf-file keys with "model")'
        )
    if has_preset:
        name = body["preset"]
        if not isinstance(name, str):
            raise bad_input(f"invalid preset: {echo(name)} (allowed: a preset's name)")
        return phyllo.Leaf.preset(name)
    return leaf_from_dict(body["leaf"])


def leaf_from_dict(leaf: Any) -> phyllo.Leaf:
    """``{"model": NAME, key: value, ...}`` as a :class:`phyllo.Leaf`."""
    if not isinstance(leaf, Mapping):
        raise TypeError(
            f"invalid leaf: {echo(leaf)} (allowed: an object of leaf-file keys with "
            '"model")'
        )
    params = dict(leaf)
    if "model" not in params:
        raise bad_input(f"leaf: missing key `model` (one of {_models_text()})")
    model = params.pop("model")
    if not isinstance(model, str):
        raise TypeError(f"unknown model: {echo(model)} (allowed: {_models_text()})")
    return phyllo.Leaf(model=model, **params)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise bad_input(f"invalid leaf value: {value!r} (allowed: finite numbers)")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    raise bad_input(
        f"invalid leaf value: {echo(value)} (allowed: numbers, text, booleans)"
    )


def leaf_toml(leaf: phyllo.Leaf, note: str | None = None) -> str:
    """The leaf file of ``leaf`` (TOML, the keys of ``leaf.to_dict()`` in order,
    numbers in their shortest round-trip form), which ``phyllo spectrum --leaf``
    and :meth:`phyllo.Leaf.from_file` read back to an equal leaf."""
    lines = ["# A phyllo leaf file: phyllo spectrum --leaf FILE"]
    if note:
        lines.append("# " + " ".join(note.split()))
    for k, v in leaf.to_dict().items():
        if v is not None:
            lines.append(f"{k} = {_toml_value(v)}")
    text = "\n".join(lines) + "\n"
    if phyllo.Leaf.from_toml(text) != leaf:
        raise RuntimeError("internal error: the leaf file does not read back")
    return text


def display_name(filename: Any) -> str:
    """A client's file name for messages only (never a path): its last part, one
    line, at most 80 characters."""
    name = str(filename) if isinstance(filename, str) and filename else "upload"
    name = name.replace("\\", "/").rsplit("/", 1)[-1] or "upload"
    name = "".join(c if c.isprintable() else "?" for c in name)
    return name if len(name) <= _ECHO else name[: _ECHO - 3] + "..."


def leaf_from_upload(text: Any, filename: Any, model: Any) -> phyllo.Leaf:
    """An uploaded leaf file (TOML with ``model``, or a reference ABM-B/ABM-U JSON
    sample with ``model``): written into a new temporary directory under a fixed
    name, read by :meth:`phyllo.Leaf.from_file`, removed; messages name the
    client's file name, never the temporary path."""
    if not isinstance(text, str):
        raise TypeError(f"invalid text: {echo(text)} (allowed: the leaf file's text)")
    if model is not None and not isinstance(model, str):
        raise TypeError(f"invalid model: {echo(model)} (allowed: abmb or abmu)")
    name = display_name(filename)
    with tempfile.TemporaryDirectory(prefix="phyllo-serve-") as d:
        path = os.path.join(d, "leaf")
        with open(path, "x", encoding="utf-8") as f:
            f.write(text)
        try:
            return phyllo.Leaf.from_file(path, model=model)
        except ValueError as e:
            raise bad_input(str(e).replace(path, name)) from None


def _grid_text(w: Any) -> str:
    """A wavelength grid as the command line's ``START:END:STEP`` where it is one."""
    w = [float(x) for x in w]
    if len(w) > 2:
        step = w[1] - w[0]
        if all(abs((b - a) - step) < 1e-9 for a, b in itertools.pairwise(w)):
            return f"{w[0]:g}:{w[-1]:g}:{step:g}"
    return ",".join(f"{x:g}" for x in w)


def models() -> list[dict[str, Any]]:
    """Each model: ``name``, its parameter table (``parameters``, the core's, as
    is), ``choices`` and ``flags`` (non-numeric keys), and from a preset leaf of it
    ``wavelength_range_nm`` and ``default_wavelengths`` (``START:END:STEP``)."""
    presets = phyllo.presets()
    out = []
    for m in _phyllo.MODELS:
        info: dict[str, Any] = {
            "name": m,
            "parameters": _phyllo.parameters(m),
            "choices": CHOICES.get(m, {}),
            "flags": FLAGS.get(m, []),
        }
        preset = next((p["name"] for p in presets if p["model"] == m), None)
        if preset is not None:
            leaf = phyllo.Leaf.preset(preset)
            info["wavelength_range_nm"] = list(leaf.wavelength_range_nm)
            info["default_wavelengths"] = _grid_text(leaf.default_wavelengths_nm())
        out.append(info)
    return out


def presets() -> list[dict[str, Any]]:
    """Each preset (``name``, ``model``, ``source``) with its ``leaf`` dict."""
    return [
        {**p, "leaf": phyllo.Leaf.preset(p["name"]).to_dict()} for p in phyllo.presets()
    ]
