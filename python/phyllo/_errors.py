"""phyllo's exceptions: bad input is a :class:`PhylloError`, a ``ValueError`` whose
message is one line naming the field, the value and what is allowed.

- :class:`InvalidParameter`: a value outside what its field allows (the core's
  ``InvalidParameter``, ``UnknownPreset`` and ``UnknownModel``, and the Python
  layer's checks), with ``field``, ``value`` and ``allowed`` as attributes, read
  from the message ``invalid FIELD: VALUE (allowed: ALLOWED)``;
- :class:`LeafFileError`: a leaf description that cannot be read (malformed TOML or
  JSON, an unknown or missing key): the core's ``Parse``;
- :class:`PhylloError` itself for the rest (``field``, ``value`` and ``allowed``
  ``None`` where the message does not name them).

Below every other module of the package (it imports nothing of phyllo), so that the
compiled core and every module can raise them.
"""

from __future__ import annotations

import re

__all__ = ["InvalidParameter", "LeafFileError", "PhylloError", "bad_input"]

#: ``invalid FIELD: VALUE (allowed: ALLOWED)``, and ``unknown preset|model: NAME
#: (allowed: ...)``; the value may hold parentheses of its own, the allowed text
#: runs to the last ``)``.
_SHAPE = re.compile(
    r"^(?:invalid (?P<field>[^:]+)|unknown (?P<kind>preset|model)): "
    r"(?P<value>.*?) \(allowed: (?P<allowed>.*)\)$",
    re.DOTALL,
)


class PhylloError(ValueError):
    """Bad input to phyllo. ``str(e)`` is one line; ``field``, ``value`` and
    ``allowed`` name what was wrong where the message says so (else ``None``)."""

    field: str | None
    value: str | None
    allowed: str | None

    def __init__(self, message: str) -> None:
        super().__init__(message)
        m = _SHAPE.match(message) if isinstance(message, str) else None
        if m is None:
            self.field = self.value = self.allowed = None
        else:
            self.field = m["field"] if m["field"] is not None else m["kind"]
            self.value, self.allowed = m["value"], m["allowed"]


class InvalidParameter(PhylloError):
    """A value outside what its field allows: ``field``, ``value`` (as the message
    shows it) and ``allowed``."""


class LeafFileError(PhylloError):
    """A leaf description (TOML, JSON, a reference sample file) that cannot be
    read."""


def bad_input(message: str) -> PhylloError:
    """The exception for a one-line bad-input ``message``: :class:`InvalidParameter`
    where it reads ``invalid FIELD: VALUE (allowed: ALLOWED)``, else
    :class:`PhylloError`."""
    if isinstance(message, str) and _SHAPE.match(message):
        return InvalidParameter(message)
    return PhylloError(message)
