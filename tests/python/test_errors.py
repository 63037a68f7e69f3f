"""Bad input raises phyllo's exception family: :class:`phyllo.PhylloError` (a
``ValueError``), :class:`phyllo.InvalidParameter` with ``field``, ``value`` and
``allowed`` for a value its field does not allow, :class:`phyllo.LeafFileError` for
a leaf that cannot be read; from the compiled core's error kinds and from the
Python layer's checks alike, the message the one line it always was."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import phyllo
from phyllo._errors import bad_input

PACKAGE = Path(phyllo.__file__).resolve().parent
SOY = phyllo.Leaf.preset("soybean-1997")


@pytest.mark.parametrize(
    ("call", "field", "value", "allowed"),
    [
        (lambda: phyllo.Leaf.preset("x"), "preset", '"x"', "soybean-1997, "),
        (lambda: SOY.replace(ob=-1.0), "ob", "-1", "a finite number >= 0"),
        (
            lambda: phyllo.spectrum(SOY, side="up"),
            "side",
            '"up"',
            "adaxial, abaxial or both",
        ),
        (
            lambda: phyllo.spectrum(SOY, wavelengths_nm=[800.0], estimator="exact"),
            "wavelength_nm",
            "800",
            "400 to 700 nm, the abm97 model's range",
        ),
        # The Python layer's own checks.
        (
            lambda: phyllo.Bsdf(SOY).sample(np.zeros((2, 2)), [550.0]),
            "wi",
            "shape (2, 2)",
            "unit vectors",
        ),
    ],
)
def test_a_bad_value_is_an_invalid_parameter_naming_it(call, field, value, allowed):
    with pytest.raises(phyllo.InvalidParameter) as e:
        call()
    err = e.value
    assert isinstance(err, phyllo.PhylloError) and isinstance(err, ValueError)
    assert (err.field, err.value) == (field, value)
    assert err.allowed.startswith(allowed), err.allowed
    assert "\n" not in str(err)


def test_a_leaf_file_that_cannot_be_read_is_a_leaf_file_error():
    with pytest.raises(phyllo.LeafFileError) as e:
        phyllo.Leaf.from_toml('model = "abm97"\neta_c = \n')
    assert isinstance(e.value, ValueError) and "\n" not in str(e.value)


def test_bad_input_picks_the_class_from_the_message():
    e = bad_input("invalid incidence_deg: 95 (allowed: 0 to 90 (exclusive), degrees)")
    assert type(e) is phyllo.InvalidParameter
    assert (e.field, e.value) == ("incidence_deg", "95")
    assert e.allowed == "0 to 90 (exclusive), degrees"
    e = bad_input("cannot read leaf.toml: no such file")
    assert type(e) is phyllo.PhylloError and e.field is None


def test_the_python_layer_raises_no_bare_value_error():
    """Every bad-input error of the package is made by ``bad_input``."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            # Raised, or made to be raised later: either way through bad_input.
            f = node.func if isinstance(node, ast.Call) else None
            if isinstance(f, ast.Name) and f.id == "ValueError":
                found.append(f"{path.relative_to(PACKAGE)}:{node.lineno}")
    assert found == []
