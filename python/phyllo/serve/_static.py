"""The page's files, served so that no request can leave their directory.

A request path is refused (HTTP 400) when it has a ``..`` or ``.`` segment, an empty
segment, a backslash, a NUL or control character, or an encoded ``/``, ``\\`` or
``%`` (``%2F``, ``%5C``, ``%25``: the raw path is read, before any decoding); it is
then walked one segment at a time from the directory with ``O_NOFOLLOW`` relative to
the directory opened before it, so a symbolic link anywhere on the way (the last
segment included) is refused (404) as if it were absent, and only a regular file is
served. ``/`` is ``index.html``.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from urllib.parse import unquote

from starlette.requests import Request
from starlette.responses import JSONResponse, Response

#: The built page (tools/explorer: ``npm run build``).
STATIC_DIR = Path(__file__).resolve().parent / "static"

_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".json": "application/json",
    ".png": "image/png",
    ".svg": "image/svg+xml",
    ".txt": "text/plain; charset=utf-8",
    ".ico": "image/x-icon",
}
_ENCODED_REFUSED = ("%2f", "%5c", "%25", "%00")
#: Largest file served, bytes (the bundle is about 100 KB).
_MAX_FILE_BYTES = 16 << 20


def _error(status: int, message: str) -> JSONResponse:
    return JSONResponse({"error": message}, status_code=status)


def _segments(raw_path: bytes) -> list[str] | str:
    """The path's segments, or why it is refused."""
    raw = raw_path.decode("latin-1")
    lowered = raw.lower()
    for enc in _ENCODED_REFUSED:
        if enc in lowered:
            return f"an encoded {unquote(enc)!r}"
    try:
        path = unquote(raw, errors="strict")
    except UnicodeDecodeError:
        return "an encoded byte that is not UTF-8"
    if "\\" in path:
        return "a backslash"
    if any(ord(c) < 32 or ord(c) == 127 for c in path):
        return "a control character"
    if not path.startswith("/"):
        return "no leading /"
    parts = path[1:].split("/")
    if parts == [""]:
        return ["index.html"]
    for p in parts:
        if p == "":
            return "an empty segment"
        if p in (".", ".."):
            return f"a {p!r} segment"
    return parts


def _open_beneath(root: Path, parts: list[str]) -> int | None:
    """A descriptor of the regular file ``root/parts...``, every segment opened
    with ``O_NOFOLLOW`` relative to the one before; ``None`` if absent, a link or
    not a regular file."""
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
    dir_flags = flags | getattr(os, "O_DIRECTORY", 0)
    try:
        fd = os.open(root, dir_flags)
    except OSError:
        return None
    try:
        for p in parts[:-1]:
            nxt = os.open(p, dir_flags, dir_fd=fd)
            os.close(fd)
            fd = nxt
        ffd = os.open(parts[-1], flags | getattr(os, "O_NONBLOCK", 0), dir_fd=fd)
    except OSError:
        return None
    finally:
        os.close(fd)
    if not stat.S_ISREG(os.fstat(ffd).st_mode):
        os.close(ffd)
        return None
    return ffd


def static_endpoint(root: Path):
    """The Starlette endpoint serving ``root``'s files (``GET``, ``HEAD``)."""

    async def endpoint(request: Request) -> Response:
        parts = _segments(request.scope.get("raw_path") or request.url.path.encode())
        if isinstance(parts, str):
            return _error(400, f"invalid path: refused, it has {parts}")
        fd = _open_beneath(root, parts)
        if fd is None:
            return _error(404, f"not found: /{'/'.join(parts)}")
        with os.fdopen(fd, "rb") as f:
            data = f.read(_MAX_FILE_BYTES + 1)
        if len(data) > _MAX_FILE_BYTES:
            return _error(404, f"not found: /{'/'.join(parts)}")
        ctype = _TYPES.get(
            os.path.splitext(parts[-1])[1].lower(), "application/octet-stream"
        )
        body = b"" if request.method == "HEAD" else data
        headers = {"cache-control": "no-cache", "content-length": str(len(data))}
        return Response(body, media_type=ctype, headers=headers)

    return endpoint
