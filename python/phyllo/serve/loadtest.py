"""A load test of ``phyllo serve`` on 127.0.0.1: a benchmark, run on demand.

    python -m phyllo.serve.loadtest [--requests 2000] [--clients 16] [--out FILE.json]

It starts a server (``python -m phyllo.serve --port 0``) unless ``--url`` names one,
sends a warm-up round, then ``--requests`` spectrum requests from ``--clients``
concurrent clients (threads, each with its own keep-alive connection): the soybean
leaf of Baranoski & Rokne (1997) with a chlorophyll content drawn per request, both
sides, 400-700 nm every 5 nm, exact solver, as the page sends them while a slider
moves. It prints the latency percentiles, the throughput, the errors (any answer
but 200, or none) and the server's resident memory after the warm-up, half-way and
at the end, and writes them as JSON with ``--out``.

:class:`ServerProcess` (a server in a child process on a free port, stopped by its
PID) is also what the tests use.
"""

from __future__ import annotations

import argparse
import http.client
import json
import os
import random
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any
from urllib.parse import urlsplit

if TYPE_CHECKING:
    from typing_extensions import Self

_URL_LINE = re.compile(r"(http://\S+?)/?(?:,|\s|$)")


class ServerProcess:
    """``python -m phyllo.serve --port 0 ARGS`` in a child process: ``url`` once it
    listens, ``rss_kib()`` its resident memory, ``stop()`` by SIGTERM to its PID
    (SIGKILL after ``timeout`` seconds)."""

    def __init__(
        self,
        *args: str,
        python: str = sys.executable,
        timeout: float = 30.0,
        env: dict[str, str] | None = None,
    ):
        self.args = ["--port", "0", *args] if "--port" not in args else list(args)
        self.python = python
        self.env = env
        self.timeout = timeout
        self.proc: subprocess.Popen[str] | None = None
        self.url = ""
        self.first_line = ""

    def start(self) -> ServerProcess:
        self.proc = subprocess.Popen(
            [self.python, "-m", "phyllo.serve", *self.args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=self.env,
        )
        line: list[str] = []
        reader = threading.Thread(
            target=lambda: line.append(self.proc.stdout.readline()), daemon=True
        )
        reader.start()
        reader.join(self.timeout)
        if not line or not line[0]:
            self.stop()
            raise RuntimeError("phyllo serve did not say where it listens")
        self.first_line = line[0].strip()
        m = _URL_LINE.search(self.first_line)
        if m is None:
            self.stop()
            raise RuntimeError(f"no address in: {self.first_line}")
        self.url = m.group(1)
        return self

    @property
    def pid(self) -> int:
        assert self.proc is not None
        return self.proc.pid

    @property
    def address(self) -> tuple[str, int]:
        u = urlsplit(self.url)
        return u.hostname or "127.0.0.1", u.port or 80

    def rss_kib(self, children: bool = True) -> int:
        """Resident memory of the server process, KiB (Linux /proc), with its child
        processes (the solver's workers) unless ``children`` is false."""
        pids = [self.pid]
        if children:
            i = 0
            while i < len(pids):
                pids += _children(pids[i])
                i += 1
        return sum(_rss_kib(p) for p in pids)

    def stop(self) -> tuple[int | None, str]:
        """Stop it (SIGTERM to its PID, then SIGKILL); ``(exit code, stderr)``."""
        if self.proc is None:
            return None, ""
        if self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(self.timeout)
            except subprocess.TimeoutExpired:
                os.kill(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        err = self.proc.stderr.read() if self.proc.stderr else ""
        for stream in (self.proc.stdout, self.proc.stderr):
            if stream:
                stream.close()
        return self.proc.returncode, err

    def __enter__(self) -> Self:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _rss_kib(pid: int) -> int:
    try:
        with open(f"/proc/{pid}/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return 0


def _children(pid: int) -> list[int]:
    out: list[int] = []
    try:
        for task in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{task}/children", encoding="ascii") as f:
                out += [int(x) for x in f.read().split()]
    except OSError:
        pass
    return out


def _body(rng: random.Random) -> bytes:
    leaf = {
        "model": "abm97",
        "eta_c": 1.6,
        "ob": 5.0,
        "eta_m": 1.41,
        "chlorophyll_ug_cm2": round(rng.uniform(5.0, 80.0), 2),
        "mesophyll_thickness_cm": 0.0072,
        "eta_a": 1.42,
    }
    body = {
        "leaf": leaf,
        "side": "both",
        "wavelengths": "400:700:5",
        "estimator": "exact",
    }
    return json.dumps(body).encode()


def _client(
    host: str, port: int, n: int, seed: int, latencies: list[float], errors: list[str]
) -> None:
    rng = random.Random(seed)
    conn = http.client.HTTPConnection(host, port, timeout=60)
    headers = {"content-type": "application/json", "host": f"127.0.0.1:{port}"}
    for _ in range(n):
        body = _body(rng)
        t0 = time.perf_counter()
        try:
            conn.request("POST", "/api/spectrum", body=body, headers=headers)
            r = conn.getresponse()
            data = r.read()
            dt = time.perf_counter() - t0
            if r.status != 200 or not data.startswith(b"{"):
                errors.append(f"HTTP {r.status}: {data[:120]!r}")
            else:
                latencies.append(dt)
        except (OSError, http.client.HTTPException) as e:
            errors.append(f"{type(e).__name__}: {e}")
            conn.close()
            conn = http.client.HTTPConnection(host, port, timeout=60)
    conn.close()


def _round(host: str, port: int, requests: int, clients: int, seed: int) -> dict:
    per = [
        requests // clients + (1 if i < requests % clients else 0)
        for i in range(clients)
    ]
    latencies: list[float] = []
    errors: list[str] = []
    threads = [
        threading.Thread(
            target=_client, args=(host, port, n, seed + i, latencies, errors)
        )
        for i, n in enumerate(per)
    ]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return {
        "wall_s": time.perf_counter() - t0,
        "latencies": latencies,
        "errors": errors,
    }


def _memory(server: ServerProcess) -> dict[str, int]:
    return {"server": server.rss_kib(children=False), "with_workers": server.rss_kib()}


def _percentile(sorted_values: list[float], q: float) -> float:
    if not sorted_values:
        return float("nan")
    k = min(len(sorted_values) - 1, max(0, round(q / 100 * (len(sorted_values) - 1))))
    return sorted_values[k]


def run(
    requests: int = 2000,
    clients: int = 16,
    warmup: int = 200,
    url: str | None = None,
    seed: int = 1,
) -> dict[str, Any]:
    """The load test; its report as a dict (latencies in ms, memory in KiB)."""
    server = None if url else ServerProcess().start()
    try:
        u = urlsplit(url or server.url)
        host, port = u.hostname or "127.0.0.1", u.port or 80
        _round(host, port, warmup, clients, seed + 10_000)
        rss = [_memory(server)] if server else []
        half = requests // 2
        first = _round(host, port, half, clients, seed)
        if server:
            rss.append(_memory(server))
        second = _round(host, port, requests - half, clients, seed + 1000)
        if server:
            rss.append(_memory(server))
    finally:
        if server:
            server.stop()
    lat = sorted(first["latencies"] + second["latencies"])
    ms = [x * 1e3 for x in lat]
    wall = first["wall_s"] + second["wall_s"]
    errors = first["errors"] + second["errors"]
    report = {
        "requests": requests,
        "clients": clients,
        "ok": len(lat),
        "errors": len(errors),
        "error_examples": errors[:5],
        "latency_ms": {
            "p50": round(_percentile(ms, 50), 1),
            "p90": round(_percentile(ms, 90), 1),
            "p99": round(_percentile(ms, 99), 1),
            "max": round(ms[-1], 1) if ms else None,
            "mean": round(sum(ms) / len(ms), 1) if ms else None,
        },
        "throughput_per_s": round(len(lat) / wall, 1) if wall else None,
        "wall_s": round(wall, 2),
        "rss_kib": dict(zip(("after_warmup", "half_way", "end"), rss)),
        "cpus": os.cpu_count(),
        "load_average": [round(x, 2) for x in os.getloadavg()],
    }
    return report


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m phyllo.serve.loadtest", description=__doc__.split("\n\n")[0]
    )
    p.add_argument("--requests", type=int, default=2000)
    p.add_argument("--clients", type=int, default=16)
    p.add_argument("--warmup", type=int, default=200)
    p.add_argument("--url", default=None, help="a running server (default: start one)")
    p.add_argument("--out", default=None, help="write the report as JSON here")
    a = p.parse_args(argv)
    if a.requests < 1 or a.clients < 1 or a.warmup < 0:
        p.error("--requests and --clients must be >= 1, --warmup >= 0")
    report = run(a.requests, a.clients, a.warmup, a.url)
    lat = report["latency_ms"]
    rss = report["rss_kib"]
    print(
        f"{report['requests']} spectrum requests from {report['clients']} clients: "
        f"p50 {lat['p50']} ms, p90 {lat['p90']} ms, p99 {lat['p99']} ms, max "
        f"{lat['max']} ms; {report['throughput_per_s']} requests/s; errors "
        f"{report['errors']}"
    )
    for who in ("server", "with_workers") if rss else ():
        marks = ", ".join(
            f"{k.replace('_', ' ')} {v[who] / 1024:.1f} MiB" for k, v in rss.items()
        )
        print(f"memory (RSS), {who.replace('_', ' ')}: {marks}")
    print(f"cpus {report['cpus']}, load average {report['load_average']}")
    if a.out:
        with open(a.out, "w", encoding="utf-8") as f:
            json.dump(report, f, indent=2)
            f.write("\n")
    return 1 if report["errors"] else 0


if __name__ == "__main__":
    sys.exit(main())
