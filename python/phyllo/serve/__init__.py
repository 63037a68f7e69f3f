"""The leaf explorer: ``phyllo serve`` (``python -m phyllo.serve``), a local web app.

A page that draws the adaxial and abaxial reflectance and transmittance of a leaf
from the exact solver (milliseconds a spectrum) and redraws them while a parameter's
slider moves; shows a shipped LOPEX93 spectrum on top with the RMS difference; and
draws the goniophotometer's BRDF and BTDF in the plane of incidence (the paper's
Figure 7) from a Monte Carlo run in the background, bounded in rays and time and
cancelled when the inputs change; fits the leaf to a shipped or uploaded measured
spectrum (:func:`phyllo.invert`, bounded in wavelengths, free parameters and time)
and shows the fitted values with their standard deviations. It downloads the
spectra as CSV (the command line's) and the leaf as a TOML leaf file (which
``phyllo spectrum --leaf`` reads).

The server is Starlette on uvicorn over phyllo's Python API (:func:`create_app`);
the page is built from ``tools/explorer`` (npm: uPlot, bundled by esbuild) into
``static/``. Its JSON API and its safety rules are in the modules' docstrings:
``_app`` (routes), ``_spectrum``, ``_invert`` (fits), ``_gonio``, ``_guard`` (hosts,
bodies, headers), ``_static`` (files).

>>> from phyllo.serve import create_app
>>> app = create_app()   # an ASGI application: uvicorn.run(app, port=8765)
"""

from __future__ import annotations

from typing import Any

from phyllo.serve._cli import main

__all__ = ["create_app", "main"]


def create_app(
    static_dir: Any = None,
    allowed_hosts: Any = ("127.0.0.1", "localhost", "[::1]"),
    gonio_threads: int | None = None,
) -> Any:
    """The explorer as an ASGI application (Starlette; imported here, so that
    ``phyllo serve`` can say in one line that Starlette is missing). ``static_dir``:
    the page's directory (default the built page shipped with the package);
    ``allowed_hosts``: the ``Host`` names accepted (``None``: any); ``gonio_threads``:
    threads of each goniophotometer run (default all cores but one)."""
    from phyllo.serve._app import create_app as make

    return make(static_dir, allowed_hosts, gonio_threads)
