"""``phyllo serve`` (``python -m phyllo.serve``): the leaf explorer's command line.

It listens on the loopback address unless ``--host`` names another, and then says
so on its first line; it prints its address, serves until SIGINT or SIGTERM, and
then stops in one line with exit code 130 or 143. Bad options: one line, exit 2.
"""

from __future__ import annotations

import argparse
import ipaddress
import re
import signal
import socket
import sys
import threading
import warnings
import webbrowser
from collections.abc import Sequence
from typing import Any

PROG = "phyllo serve"
DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2, as phyllo's other commands."""

    def error(self, message: str) -> Any:
        m = re.match(r"argument (-*)([^:/ ]+)[^:]*: (.*)", message, re.DOTALL)
        if m and m.group(3).startswith(f"invalid {m.group(1)}{m.group(2)}"):
            message = m.group(3)
        self.exit(2, f"{PROG}: {' '.join(message.split())}\n")


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        port = -1
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(
            f"invalid --port: {text!r} (allowed: an integer from 0 to 65535; 0 picks a "
            "free one)"
        )
    return port


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog=PROG,
        description=(
            "The leaf explorer: a local web page that redraws both faces' reflectance "
            "and transmittance from the exact solver while you move a parameter, "
            "beside the shipped LOPEX93 spectra, with the goniophotometer's BRDF and "
            "BTDF from a bounded Monte Carlo run in the background."
        ),
        epilog=(
            "It listens on 127.0.0.1 (this machine only) unless --host names another "
            "address; there is no password, so any other address lets everyone who "
            "can reach it use it. SIGINT or SIGTERM stops it (exit code 130 or 143)."
        ),
    )
    p.add_argument(
        "--port",
        type=_port,
        default=DEFAULT_PORT,
        metavar="N",
        help=f"TCP port (default {DEFAULT_PORT}; 0 picks a free one)",
    )
    p.add_argument(
        "--host",
        default=DEFAULT_HOST,
        metavar="ADDRESS",
        help=f"address to listen on (default {DEFAULT_HOST}, the loopback address)",
    )
    p.add_argument("--open", action="store_true", help="open the page in a browser")
    p.add_argument(
        "--static-dir",
        metavar="DIR",
        default=None,
        help="serve the page from DIR instead of the built one shipped (development)",
    )
    return p


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _bind(host: str, port: int) -> socket.socket:
    """A listening socket on ``host:port`` (``OSError`` if it cannot be had)."""
    family, kind, proto, _, address = socket.getaddrinfo(
        host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE
    )[0]
    sock = socket.socket(family, kind, proto)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind(address)
        sock.listen(128)
    except OSError:
        sock.close()
        raise
    sock.set_inheritable(True)
    return sock


def _url(sock: socket.socket) -> str:
    host, port = sock.getsockname()[:2]
    shown = f"[{host}]" if ":" in host else host
    return f"http://{shown}:{port}/"


class _Stopped(Exception):
    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _stop(signum: int, frame: Any) -> None:
    raise _Stopped(signum)


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    # A signal that lands while uvicorn starts its event loop stops it before the
    # server's coroutine runs; the stop is said in one line, not by the interpreter's
    # warning about the coroutine left unawaited.
    warnings.filterwarnings(
        "ignore",
        message="coroutine 'Server.serve' was never awaited",
        category=RuntimeWarning,
    )
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, _stop)
    try:
        return _serve(args)
    except Exception as e:
        # A signal during start-up can land inside a library that wraps what it
        # catches (logging's dictConfig re-raises it as a ValueError): the stop is
        # then the cause of the exception, not the exception.
        stopped = _stopped_in(e)
        if stopped is None:
            raise
        # A signal inside the event loop's constructor leaves a half-built loop
        # whose finaliser fails when it is collected; the process is stopping and
        # says so in one line, so such errors at exit are not printed.
        sys.unraisablehook = lambda _: None
        print(f"{PROG}: stopped ({stopped})", file=sys.stderr)
        return 128 + stopped.signum


def _stopped_in(e: BaseException | None) -> _Stopped | None:
    """The :class:`_Stopped` that ``e`` is or was caused by, if any."""
    seen = set()
    while e is not None and id(e) not in seen:
        if isinstance(e, _Stopped):
            return e
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return None


def _open(browser: webbrowser.BaseBrowser, url: str) -> None:
    """Hand ``url`` to ``browser``, saying so in one line if it would not take it."""
    try:
        opened = browser.open(url)
    except Exception:  # noqa: BLE001 (a browser's failure is never the server's)
        opened = False
    if not opened:
        print(f"{PROG}: --open: the browser did not open {url}", file=sys.stderr)


def _serve(args: argparse.Namespace) -> int:
    loopback = _is_loopback(args.host)
    try:
        sock = _bind(args.host, args.port)
    except (OSError, UnicodeError) as e:
        reason = getattr(e, "strerror", None) or str(e)
        print(
            f"{PROG}: invalid --host/--port: {args.host}:{args.port} (allowed: an "
            f"address and port this machine can listen on: {reason})",
            file=sys.stderr,
        )
        return 2
    try:
        return _run(args, sock, loopback)
    finally:
        sock.close()


def _run(args: argparse.Namespace, sock: socket.socket, loopback: bool) -> int:
    try:
        import uvicorn

        from phyllo.serve._app import create_app
        from phyllo.serve._guard import LOOPBACK_NAMES
    except ImportError as e:
        print(
            f"{PROG}: needs the Python packages starlette and uvicorn ({e}): "
            "pip install 'starlette>=0.40,<2' 'uvicorn>=0.30,<1'",
            file=sys.stderr,
        )
        return 1
    app = create_app(
        static_dir=args.static_dir,
        allowed_hosts=LOOPBACK_NAMES if loopback else None,
    )
    url = _url(sock)
    if loopback:
        print(f"{PROG}: the leaf explorer at {url} (Ctrl-C stops it)", flush=True)
    else:
        print(
            f"{PROG}: the leaf explorer at {url}, listening on {args.host}, NOT only "
            "this machine (--host): anyone who can reach this address can use it, "
            "without a password (Ctrl-C stops it)",
            flush=True,
        )
    config = uvicorn.Config(
        app,
        log_level="warning",
        access_log=False,
        lifespan="on",
        timeout_graceful_shutdown=2,
        limit_concurrency=200,
        server_header=False,
    )
    server = uvicorn.Server(config)
    if args.open:
        try:
            browser = webbrowser.get()
        except webbrowser.Error:
            print(
                f"{PROG}: --open: no browser to open here (set BROWSER, or open "
                f"{url} yourself)",
                file=sys.stderr,
                flush=True,
            )
        else:
            threading.Timer(0.5, _open, args=(browser, url)).start()
    # uvicorn shuts down gracefully on SIGINT/SIGTERM, then raises the signal again
    # with the handlers above restored.
    server.run(sockets=[sock])
    return 0
