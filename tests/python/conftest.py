"""Shared fixtures: the paper's soybean leaf and one small measurement of it."""

import os
from pathlib import Path

import pytest

import phyllo

# ./test.sh runs these tests against the wheel installed in a fresh environment
# (PHYLLO_TEST_INSTALLED=1): the package must be that install, not the checkout's.
if os.environ.get("PHYLLO_TEST_INSTALLED") == "1":
    _checkout = Path(__file__).resolve().parents[2]
    assert not Path(phyllo.__file__).resolve().is_relative_to(_checkout), (
        f"phyllo imported from the source tree ({phyllo.__file__}), not the wheel"
    )
from phyllo import _llvm

# Dr.Jit reads DRJIT_LIBLLVM_PATH when it is imported, by whichever test module first
# imports Mitsuba: set it as phyllo.mitsuba does before any of them.
_llvm.use_default_libllvm()

#: Table 1 of Baranoski & Rokne (1997), as a leaf file.
SOYBEAN_TOML = """\
model = "abm97"
eta_c = 1.6
ob = 5.0
eta_m = 1.41
chlorophyll_ug_cm2 = 43.62
mesophyll_thickness_cm = 0.0072
eta_a = 1.42
"""

SOYBEAN_KWARGS = {
    "model": "abm97",
    "eta_c": 1.6,
    "ob": 5.0,
    "eta_m": 1.41,
    "chlorophyll_ug_cm2": 43.62,
    "mesophyll_thickness_cm": 0.0072,
    "eta_a": 1.42,
}


@pytest.fixture(scope="session")
def soybean():
    return phyllo.Leaf.preset("soybean-1997")


@pytest.fixture(scope="session")
def small_spectrum(soybean):
    """Both sides, five wavelengths, 20,000 rays each, analog estimator."""
    return phyllo.spectrum(
        soybean,
        side="both",
        wavelengths_nm=[450, 500, 550, 600, 650],
        rays=20_000,
        seed=7,
        estimator="analog",
    )


@pytest.fixture(scope="module")
def server():
    """``phyllo serve`` in a child process on 127.0.0.1 (a free port) for one test
    module, stopped by its PID with SIGTERM: it must say so in one line."""
    from phyllo.serve.loadtest import ServerProcess

    s = ServerProcess().start()
    yield s
    rc, err = s.stop()
    assert rc == 143 and err.strip() == "phyllo serve: stopped (SIGTERM)", (rc, err)
