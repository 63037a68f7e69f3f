"""What every result of an instrument shares: the leaf and instrument it came from,
its JSON and CSV forms, saving them, and drawing it.

A result's text is the command line's: :meth:`Result.to_text` hands
:meth:`Result.to_json` (the CLI's JSON layout) to the core's writers
(``phyllo._phyllo.format_result``), so both front ends write the same bytes.
Drawing goes through :func:`draw`, to which :mod:`phyllo.plot` (a layer above the
results) adds one function per kind of result.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Mapping
from typing import Any, ClassVar

from phyllo import _phyllo
from phyllo._errors import bad_input
from phyllo._utils import OutputFile, checked, json_object, key


class Result:
    """A measurement: ``leaf`` and ``instrument`` (the dicts of its JSON form),
    :meth:`to_json`, :meth:`from_json`, :meth:`to_text`, :meth:`to_csv`,
    :meth:`save` and :meth:`plot`."""

    #: The core writer's name for this kind of result (``format_result``'s ``kind``).
    KIND: ClassVar[str] = ""
    #: What a message calls a JSON object that should be one.
    WHAT: ClassVar[str] = "result"

    def __init__(
        self, leaf: Mapping[str, Any], instrument: Mapping[str, Any] | None
    ) -> None:
        self._leaf = dict(leaf)
        self._instrument = None if instrument is None else dict(instrument)

    @property
    def leaf(self) -> dict[str, Any]:
        """The leaf's parameters, with its ``model`` (a copy)."""
        return dict(self._leaf)

    @property
    def instrument(self) -> dict[str, Any]:
        """The instrument's settings (a copy)."""
        return dict(self._instrument or {})

    @classmethod
    def from_json(cls, obj: Mapping[str, Any] | str) -> Any:
        """The result of a JSON object (or its text) of the command line or of
        :meth:`to_json`; ``ValueError`` if it is not one."""
        return cls._from_object(json_object(obj, cls.WHAT))

    @classmethod
    def _from_object(cls, obj: Mapping[str, Any]) -> Any:
        raise NotImplementedError

    @classmethod
    def _parts(
        cls, obj: Mapping[str, Any], *, nonempty: bool = False
    ) -> tuple[Mapping[str, Any], Mapping[str, Any], list[Any]]:
        """``leaf``, ``instrument`` and ``results`` of ``{"leaf", "instrument",
        "results"}``, checked."""
        leaf = checked(key(obj, "leaf", cls.WHAT), Mapping, "leaf", "an object")
        instrument = checked(
            key(obj, "instrument", cls.WHAT), Mapping, "instrument", "an object"
        )
        results = checked(key(obj, "results", cls.WHAT), list, "results", "a list")
        if nonempty and not results:
            raise bad_input("invalid results: empty (allowed: at least one)")
        return leaf, instrument, results

    def to_json(self) -> dict[str, Any]:
        """The JSON object of the command line (plain Python values)."""
        raise NotImplementedError

    def to_text(self, format: str = "csv") -> str:
        """The command line's text of this result: ``format`` ``"csv"`` or
        ``"json"`` (indented, with a final newline)."""
        return _phyllo.format_result(self.KIND, self.to_json(), format)

    def to_csv(self, path: str | os.PathLike[str] | None = None) -> str:
        """The command line's CSV. Returns the text; with ``path``, also writes it
        there (atomically for a regular file; see :meth:`save`)."""
        out = None if path is None else OutputFile("path", path)
        text = self.to_text("csv")
        if out is not None:
            out.write(text.encode())
        return text

    def save(self, path: str | os.PathLike[str], format: str | None = None) -> None:
        """Write the CSV or JSON text (``format``; default by the suffix: ``.json``
        gives JSON, anything else CSV) to ``path`` as the command line writes its
        ``--out``: a regular file atomically (a temporary file in the same
        directory, then a rename; an existing file keeps its permissions, a new one
        gets 0644), through a symbolic link to its target, in place into a device or
        a named pipe."""
        out = OutputFile("path", path)
        if format is None:
            format = "json" if out.shown.lower().endswith(".json") else "csv"
        out.write(self.to_text(format).encode())

    def plot(self, path: str | os.PathLike[str] | None = None, **options: Any) -> Any:
        """Draw the result (needs matplotlib); with ``path`` (a ``.png``), also save
        it there. Returns the matplotlib Figure."""
        return draw(self, path, **options)


@functools.singledispatch
def draw(
    result: Result, path: str | os.PathLike[str] | None = None, **options: Any
) -> Any:
    """Draw ``result``: the function :mod:`phyllo.plot` registered for its kind."""
    raise TypeError(f"no figure for a {type(result).__name__}")
