"""The package's extras install what the modules behind them import: every
third-party module a phyllo module imports (at any level, by the AST) belongs to a
distribution that numpy, the extra named for that module, or a dependency of those
provides; and ``phyllo[all]`` holds every extra."""

from __future__ import annotations

import ast
import re
import sys
from importlib import metadata
from pathlib import Path

import pytest
import tomllib

import phyllo

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = Path(phyllo.__file__).resolve().parent

#: The extra each module (or subpackage) of phyllo needs beyond numpy, besides
#: ``plot`` (matplotlib: any module that draws imports it where it draws, and says
#: ``pip install 'phyllo[plot]'`` without it).
EXTRA_OF = {
    "lut": "lut",
    "serve": "serve",
    "invert": "invert",
    "compare": "invert",
    "canopy": "canopy",
    "bands": "bands",
    "mitsuba.py": "mitsuba",
    "render.py": "mitsuba",
    "colours.py": "colour",
}
#: Imports a module makes only for an optional feature (PROSPECT-D beside phyllo's
#: fits; xarray input, which brings xarray with it), by module: {module: {import
#: name: the extra that provides it}}.
OPTIONAL = {
    "compare": {"prosail": "canopy"},
    "bands": {"xarray": "dask"},
}


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def _name(requirement: str) -> str:
    return re.split(r"[\s<>=!~;\[]", requirement, maxsplit=1)[0].lower()


def _extra(extras: dict[str, list[str]], extra: str) -> set[str]:
    """The distributions an extra names, its own ``phyllo[...]`` extras resolved."""
    out: set[str] = set()
    for req in extras[extra]:
        m = re.fullmatch(r"phyllo\[([^\]]+)\]", req.strip())
        if m:
            for e in m.group(1).split(","):
                out |= _extra(extras, e.strip())
        else:
            out.add(_name(req))
    return out


def _closure(names: set[str]) -> set[str]:
    """The distributions and, installed here, everything they require."""
    seen: set[str] = set()
    todo = list(names)
    while todo:
        n = todo.pop().lower().replace("_", "-")
        if n in seen:
            continue
        seen.add(n)
        try:
            reqs = metadata.requires(n) or []
        except metadata.PackageNotFoundError:
            continue
        todo += [_name(r) for r in reqs if "extra ==" not in r]
    return seen


def _imports(path: Path) -> set[str]:
    """Top-level names of the modules ``path`` imports, third-party only."""
    names: set[str] = set()
    files = [path] if path.is_file() else sorted(path.rglob("*.py"))
    for f in files:
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            if isinstance(node, ast.Import):
                names |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return {n for n in names if n not in sys.stdlib_module_names and n != "phyllo"} - {
        "numpy"
    }


def _distributions(import_name: str) -> set[str]:
    found = metadata.packages_distributions().get(import_name, [])
    return {d.lower().replace("_", "-") for d in found}


def test_all_holds_every_extra():
    extras = _pyproject()["project"]["optional-dependencies"]
    every = set().union(*(_extra(extras, e) for e in extras if e != "all"))
    assert _extra(extras, "all") == every


@pytest.mark.parametrize("module", sorted(EXTRA_OF))
def test_each_extra_installs_what_its_modules_import(module):
    extras = _pyproject()["project"]["optional-dependencies"]
    optional = OPTIONAL.get(module, {})
    provided = _closure(_extra(extras, EXTRA_OF[module]) | {"numpy"})
    missing = {}
    for name in sorted(_imports(PACKAGE / module)):
        extra = optional.get(name, "plot" if name == "matplotlib" else None)
        have = provided | (_closure(_extra(extras, extra)) if extra else set())
        dists = _distributions(name)
        if not dists:
            pytest.skip(f"{name} (imported by {module}) is not installed here")
        if not dists & have:
            missing[name] = sorted(dists)
    assert missing == {}, f"phyllo[{EXTRA_OF[module]}] lacks what {module} imports"
