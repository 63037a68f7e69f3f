"""What the ``phyllo serve`` test modules share: paths, a request helper, the
server's JSON error of a request, the core's message for a call, a leaf and a slow
request, one request to the app in this process, and a request left unanswered."""

from __future__ import annotations

import http.client
import json
import shutil
import socket
import sys
import time
from pathlib import Path

import anyio
import pytest

import phyllo

ROOT = Path(__file__).resolve().parents[2]
SAMPLE_JSON = (
    ROOT
    / "crates"
    / "phyllo-core"
    / "data"
    / "npsg"
    / "samples"
    / "lopex_0141_0142.json"
)
STATIC = ROOT / "python" / "phyllo" / "serve" / "static"


def _phyllo_cli() -> str:
    here = Path(sys.executable).parent / "phyllo"
    return str(here) if here.exists() else (shutil.which("phyllo") or "phyllo")


def request(server, method, path, body=None, headers=None, raw=None):
    """``(status, headers, body bytes)``; ``body`` a JSON value, ``raw`` bytes."""
    conn = http.client.HTTPConnection(*server.address, timeout=30)
    h = {"host": f"127.0.0.1:{server.address[1]}"}
    data = raw
    if body is not None:
        data = json.dumps(body).encode()
        h["content-type"] = "application/json"
    h.update(headers or {})
    conn.request(method, path, body=data, headers=h)
    r = conn.getresponse()
    out = r.status, {k.lower(): v for k, v in r.getheaders()}, r.read()
    conn.close()
    return out


def error_of(server, method, path, body=None, **kw):
    status, headers, data = request(server, method, path, body, **kw)
    assert headers["content-type"] == "application/json", (status, data)
    return status, json.loads(data)["error"]


def core_message(fn):
    with pytest.raises(ValueError) as e:
        fn()
    return str(e.value)


SOY = phyllo.Leaf.preset("soybean-1997")
SOY_DICT = SOY.to_dict()
#: A request the exact solver takes minutes over (about 0.9 s per wavelength for both
#: faces of ABM-U on its finest grid).
SLOW = {"preset": "corn-0141", "side": "both", "wavelengths": "400:2500:1", "grid": 256}


async def _asgi(app, method, path, body=b"", content_type=b"application/json"):
    """One request to an ASGI app in this process: ``(status, body)``."""
    sent = False
    out = {"status": None, "body": b""}

    async def receive():
        nonlocal sent
        if not sent:
            sent = True
            return {"type": "http.request", "body": body, "more_body": False}
        await anyio.sleep_forever()

    async def send(message):
        if message["type"] == "http.response.start":
            out["status"] = message["status"]
        elif message["type"] == "http.response.body":
            out["body"] += message.get("body", b"")

    scope = {
        "type": "http",
        "asgi": {"version": "3.0"},
        "http_version": "1.1",
        "method": method,
        "scheme": "http",
        "path": path,
        "raw_path": path.encode(),
        "query_string": b"",
        "root_path": "",
        "client": ("127.0.0.1", 1),
        "server": ("127.0.0.1", 1),
        "headers": [(b"host", b"127.0.0.1:1"), (b"content-type", content_type)],
    }
    await app(scope, receive, send)
    return out["status"], out["body"]


def _post_and_leave(server, path, body, replaced_before):
    """POST ``body`` to ``path`` and close the connection before the answer, as a
    page that stops waiting does; then ``/api/status`` once the solver has replaced
    its worker (or after 5 s)."""
    data = json.dumps(body).encode()
    with socket.create_connection(server.address, timeout=30) as s:
        s.sendall(
            f"POST {path} HTTP/1.1\r\nHost: 127.0.0.1\r\n".encode()
            + b"Content-Type: application/json\r\n"
            + f"Content-Length: {len(data)}\r\n\r\n".encode()
            + data
        )
        time.sleep(0.3)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 5:
        status = json.loads(request(server, "GET", "/api/status")[2])
        if status["solver"]["replaced"] > replaced_before:
            break
        time.sleep(0.05)
    return status
