"""``phyllo serve``, against a server in a child process on 127.0.0.1 (a free
port, stopped by its PID): the page's files and the guard (path traversal, symbolic links, oversized bodies, hosts), and the command line."""

from __future__ import annotations

import http.client
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest

from phyllo.serve.loadtest import ServerProcess
from serve_common import ROOT, STATIC, error_of, request

# --- the page's files and the guard ----------------------------------------------


def test_the_page_and_its_bundle_are_served_with_a_strict_policy(server):
    status, headers, data = request(server, "GET", "/")
    assert status == 200 and headers["content-type"] == "text/html; charset=utf-8"
    assert data == (STATIC / "index.html").read_bytes()
    assert "script-src 'self'" in headers["content-security-policy"]
    assert headers["x-content-type-options"] == "nosniff"
    for name, ctype in (
        ("explorer.js", "text/javascript"),
        ("explorer.css", "text/css"),
    ):
        status, headers, data = request(server, "GET", f"/{name}")
        assert status == 200 and headers["content-type"].startswith(ctype)
        assert data == (STATIC / name).read_bytes()
    status, headers, data = request(server, "HEAD", "/explorer.js")
    assert status == 200 and data == b""
    assert int(headers["content-length"]) == (STATIC / "explorer.js").stat().st_size
    assert error_of(server, "GET", "/nothing.js") == (404, "not found: /nothing.js")
    assert error_of(server, "GET", "/api/nothing")[0] == 404
    assert error_of(server, "DELETE", "/api/spectrum", {})[0] == 405


TRAVERSALS = [
    "/../pyproject.toml",
    "/../../../../etc/passwd",
    "/%2e%2e/%2e%2e/pyproject.toml",
    "/..%2f..%2fpyproject.toml",
    "/..%2F..%2Fetc%2Fpasswd",
    "/%2E%2E%2F%2E%2E%2Fetc%2Fpasswd",
    "/..%5c..%5cpyproject.toml",
    "/..\\..\\pyproject.toml",
    "/%252e%252e/%252e%252e/pyproject.toml",
    "/index.html/../../pyproject.toml",
    "/./index.html",
    "//etc/passwd",
    "/%00index.html",
    "/index.html%00.js",
    "/api/../../pyproject.toml",
    "/%c0%ae%c0%ae/pyproject.toml",
]


@pytest.mark.parametrize("path", TRAVERSALS)
def test_paths_that_would_leave_the_directory_are_refused(server, path):
    status, headers, data = request(server, "GET", path)
    assert status in (400, 404), (path, status)
    assert headers["content-type"] == "application/json"
    assert b"[project]" not in data and b"root:" not in data


def test_symbolic_links_are_not_followed(tmp_path):
    static = tmp_path / "static"
    (static / "sub").mkdir(parents=True)
    (static / "index.html").write_text("<!doctype html><title>t</title>")
    (static / "sub" / "real.txt").write_text("inside")
    secret = tmp_path / "secret"
    secret.mkdir()
    (secret / "key.txt").write_text("outside")
    os.symlink(secret / "key.txt", static / "link.txt")
    os.symlink(secret, static / "dir")
    os.symlink(static / "sub" / "real.txt", static / "inner.txt")
    with ServerProcess("--static-dir", str(static)) as s:
        assert request(s, "GET", "/sub/real.txt")[:3:2] == (200, b"inside")
        for path in ("/link.txt", "/dir/key.txt", "/inner.txt", "/dir", "/sub"):
            status, _, data = request(s, "GET", path)
            assert status == 404 and b"outside" not in data and b"inside" not in data, (
                path
            )


def test_bodies_over_the_bound_are_413(server):
    from phyllo.serve._guard import MAX_BODY_BYTES

    too_big = b"{" + b" " * MAX_BODY_BYTES + b"}"
    status, message = error_of(
        server,
        "POST",
        "/api/spectrum",
        raw=too_big,
        headers={"content-type": "application/json"},
    )
    assert status == 413
    assert (
        message
        == f"invalid request body: {len(too_big)} bytes (allowed: at most {MAX_BODY_BYTES} bytes)"
    )
    # Chunked, with no length to refuse it by in advance: counted as it arrives.
    conn = http.client.HTTPConnection(*server.address, timeout=30)
    chunks = (b" " * 65536 for _ in range(MAX_BODY_BYTES // 65536 + 2))
    conn.request(
        "POST",
        "/api/spectrum",
        body=chunks,
        encode_chunked=True,
        headers={"content-type": "application/json", "host": "127.0.0.1"},
    )
    r = conn.getresponse()
    assert r.status == 413
    assert json.loads(r.read())["error"] == (
        f"invalid request body: more bytes (allowed: at most {MAX_BODY_BYTES} bytes)"
    )
    conn.close()
    # The server goes on.
    assert (
        request(server, "POST", "/api/spectrum", {"preset": "soybean-1997"})[0] == 200
    )


def test_a_post_must_be_json(server):
    status, message = error_of(
        server,
        "POST",
        "/api/spectrum",
        raw=b"preset=soybean-1997",
        headers={"content-type": "text/plain"},
    )
    assert (status, message) == (
        415,
        'invalid Content-Type: "text/plain" (allowed: application/json)',
    )


def test_only_the_loopback_names_are_hosts(server):
    port = server.address[1]
    for host in (f"localhost:{port}", f"127.0.0.1:{port}", f"[::1]:{port}"):
        assert request(server, "GET", "/api/presets", headers={"host": host})[0] == 200
    status, message = error_of(
        server, "GET", "/api/presets", headers={"host": "attacker.example:80"}
    )
    assert status == 400 and message.startswith('invalid Host: "attacker.example:80"')


# --- the command line ------------------------------------------------------------


def test_another_host_is_the_users_choice_and_the_first_line_says_so():
    with ServerProcess("--host", "0.0.0.0") as s:
        assert "listening on 0.0.0.0, NOT only this machine" in s.first_line
        assert "without a password" in s.first_line
        status, _, _ = request(
            s, "GET", "/api/presets", headers={"host": "leaf-lab.example:8765"}
        )
        assert status == 200


def test_sigint_stops_it_in_one_line():
    s = ServerProcess().start()
    os.kill(s.pid, signal.SIGINT)
    s.proc.wait(30)
    rc, err = s.stop()
    assert (rc, err) == (130, "phyllo serve: stopped (SIGINT)\n")


def test_open_hands_the_address_to_the_browser(tmp_path):
    opened = tmp_path / "opened"
    script = tmp_path / "browser.py"
    script.write_text(f"import sys; open({str(opened)!r}, 'w').write(sys.argv[1])\n")
    env = {**os.environ, "BROWSER": f"{sys.executable} {script} %s"}
    s = ServerProcess("--open", env=env).start()
    try:
        t0 = time.monotonic()
        while not opened.exists() and time.monotonic() - t0 < 10:
            time.sleep(0.05)
        assert opened.read_text() == s.url + "/"
    finally:
        s.stop()


def test_open_without_a_browser_says_so_and_serves(tmp_path):
    """No browser to hand the address to (an empty PATH for the lookup, no
    BROWSER, no display): one line says so, and the server serves."""
    env = {k: v for k, v in os.environ.items() if k not in ("BROWSER", "DISPLAY")}
    env.pop("WAYLAND_DISPLAY", None)
    env["PATH"] = str(tmp_path)
    s = ServerProcess("--open", env=env).start()
    try:
        status, _, _ = request(s, "GET", "/api/info")
        assert status == 200
    finally:
        rc, err = s.stop()
    assert rc == 143
    assert f"--open: no browser to open here (set BROWSER, or open {s.url}/" in err


def test_the_default_is_the_loopback_address(server):
    assert (
        server.first_line
        == f"phyllo serve: the leaf explorer at {server.url}/ (Ctrl-C stops it)"
    )
    assert server.url.startswith("http://127.0.0.1:")


@pytest.mark.parametrize(
    "args, message",
    [
        (
            ["--port", "70000"],
            "phyllo serve: invalid --port: '70000' (allowed: an integer from 0 to 65535; 0 picks a free one)",
        ),
        (
            ["--port", "x"],
            "phyllo serve: invalid --port: 'x' (allowed: an integer from 0 to 65535; 0 picks a free one)",
        ),
        (["--colour"], "phyllo serve: unrecognized arguments: --colour"),
    ],
)
def test_bad_options_are_one_line_and_exit_2(args, message):
    r = subprocess.run(
        [sys.executable, "-m", "phyllo.serve", *args],
        check=False,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and r.stdout == ""
    assert (
        r.stderr.strip().endswith(message.split("phyllo serve: ")[1])
        and r.stderr.count("\n") == 1
    )


def test_a_port_in_use_is_refused_in_one_line(server):
    port = str(server.address[1])
    r = subprocess.run(
        [sys.executable, "-m", "phyllo.serve", "--port", port],
        check=False,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and r.stderr.count("\n") == 1
    assert r.stderr.startswith(
        f"phyllo serve: invalid --host/--port: 127.0.0.1:{port} (allowed: "
    )


def test_the_committed_page_is_the_build_of_tools_explorer():
    explorer = ROOT / "tools" / "explorer"
    if (
        shutil.which("node") is None
        or not (explorer / "node_modules" / "esbuild").is_dir()
    ):
        pytest.skip(
            "node or tools/explorer/node_modules (npm ci --prefix tools/explorer) is missing"
        )
    r = subprocess.run(
        ["node", "build.mjs", "--check"],
        cwd=explorer,
        check=False,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
