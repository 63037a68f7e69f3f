"""phyllo.gltf: KHR_materials_diffuse_transmission leaves, checked by the Khronos glTF
validator (npm gltf-validator, tools/gltf-validator) and against the colorimetry."""

import json
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import phyllo

pytest.importorskip("colour")

from phyllo.gltf import (
    EXTENSION,
    F0,
    export_gltf,
    leaf_spectrum,
    materials,
    srgb_linear,
)

VALIDATOR_DIR = Path(__file__).resolve().parents[2] / "tools" / "gltf-validator"

#: Validates each file given and prints one JSON report per line.
VALIDATE_JS = """
const fs = require('fs');
const validator = require(process.argv[1]);
(async () => {
  for (const f of process.argv.slice(2)) {
    const report = await validator.validateBytes(
      new Uint8Array(fs.readFileSync(f)), {uri: f, maxIssues: 100});
    console.log(JSON.stringify({file: f, issues: report.issues}));
  }
})().catch((e) => { console.error(String(e)); process.exit(1); });
"""


def _validator() -> Path:
    """The validator's module, installed from the committed lock file if missing."""
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed: the Khronos glTF validator runs on Node.js")
    module = VALIDATOR_DIR / "node_modules" / "gltf-validator"
    if not module.exists() and shutil.which("npm"):
        subprocess.run(
            ["npm", "ci", "--no-audit", "--no-fund", "--prefix", str(VALIDATOR_DIR)],
            capture_output=True,
            check=False,
            timeout=300,
        )
    assert module.exists(), (
        f"gltf-validator is missing: run npm ci --prefix {VALIDATOR_DIR}"
    )
    return module


def _validate(*paths):
    module = _validator()
    r = subprocess.run(
        ["node", "-e", VALIDATE_JS, str(module), *map(str, paths)],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    return [json.loads(line) for line in r.stdout.splitlines()]


@pytest.fixture(scope="module", params=["soybean-1997", "soybean-0219"])
def exported(request, tmp_path_factory):
    out = tmp_path_factory.mktemp("gltf") / request.param
    leaf = phyllo.Leaf.preset(request.param)
    written = export_gltf(leaf, out, name=request.param)
    return leaf, out, [Path(p) for p in written]


def test_khronos_validator_reports_no_errors(exported):
    _, _, files = exported
    reports = _validate(*files)
    assert len(reports) == 2
    for rep in reports:
        issues = rep["issues"]
        errors = [m for m in issues["messages"] if m["severity"] == 0]
        assert issues["numErrors"] == 0 and not errors, rep
        assert issues["numWarnings"] == 0, rep


def _glb(path):
    data = path.read_bytes()
    magic, version, length = struct.unpack_from("<4sII", data)
    assert (magic, version, length) == (b"glTF", 2, len(data))
    n, kind = struct.unpack_from("<I4s", data, 12)
    assert kind == b"JSON"
    doc = json.loads(data[20 : 20 + n])
    m, kind = struct.unpack_from("<I4s", data, 20 + n)
    assert kind == b"BIN\0"
    return doc, data[28 + n : 28 + n + m]


def _accessor(doc, binary, i):
    acc = doc["accessors"][i]
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = np.float32 if acc["componentType"] == 5126 else np.uint16
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3}[acc["type"]]
    a = np.frombuffer(binary, dtype, acc["count"] * width, view["byteOffset"])
    return a.reshape(acc["count"], width) if width > 1 else a


def test_quad_has_one_face_per_material_facing_its_normal(exported):
    _, _, files = exported
    doc, binary = _glb(next(f for f in files if f.suffix == ".glb"))
    assert doc["extensionsUsed"] == [EXTENSION]
    prims = doc["meshes"][0]["primitives"]
    assert [p["material"] for p in prims] == [0, 1]
    assert [
        doc["materials"][p["material"]]["extras"]["phyllo"]["face"] for p in prims
    ] == [
        "adaxial",
        "abaxial",
    ]
    for prim, up in zip(prims, (1.0, -1.0)):
        pos = _accessor(doc, binary, prim["attributes"]["POSITION"]).astype(float)
        normals = _accessor(doc, binary, prim["attributes"]["NORMAL"])
        assert np.array_equal(normals, np.tile([0, up, 0], (4, 1)))
        tris = _accessor(doc, binary, prim["indices"]).reshape(-1, 3)
        for i, j, k in tris:  # counter-clockwise about the face's normal
            n = np.cross(pos[j] - pos[i], pos[k] - pos[i])
            assert n[1] * up > 0 and abs(n[0]) + abs(n[2]) == 0
        assert doc["materials"][prim["material"]]["doubleSided"] is False


def test_materials_follow_the_extensions_schema(exported):
    _, _, files = exported
    doc = json.loads(next(f for f in files if f.suffix == ".gltf").read_text())
    assert [m["name"].rsplit("-", 1)[1] for m in doc["materials"]] == [
        "adaxial",
        "abaxial",
    ]
    for m in doc["materials"]:
        ext = m["extensions"][EXTENSION]
        assert set(ext) == {
            "diffuseTransmissionFactor",
            "diffuseTransmissionColorFactor",
        }
        assert 0.0 <= ext["diffuseTransmissionFactor"] <= 1.0
        colour = ext["diffuseTransmissionColorFactor"]
        assert len(colour) == 3 and all(0.0 <= c <= 1.0 for c in colour)
        base = m["pbrMetallicRoughness"]["baseColorFactor"]
        assert len(base) == 4 and all(0.0 <= c <= 1.0 for c in base)
        assert m["pbrMetallicRoughness"]["metallicFactor"] == 0.0


def test_factors_give_back_the_leafs_albedos_at_normal_incidence(exported):
    leaf, _, _ = exported
    spec = leaf_spectrum(leaf)
    for m in materials(spec):
        info = m["extras"]["phyllo"]
        r_side, t_side = {
            "adaxial": ("adaxial", "abaxial"),
            "abaxial": ("abaxial", "adaxial"),
        }[info["face"]]
        r = srgb_linear(spec[r_side].wavelength_nm, spec[r_side].reflectance)
        t = srgb_linear(spec[t_side].wavelength_nm, spec[t_side].transmittance)
        assert np.allclose(info["reflectance"]["srgb_linear"], r, rtol=0, atol=1e-15)
        ext = m["extensions"][EXTENSION]
        d = ext["diffuseTransmissionFactor"]
        base = np.array(m["pbrMetallicRoughness"]["baseColorFactor"][:3])
        trans = np.array(ext["diffuseTransmissionColorFactor"])
        if not info["clipped"]:
            assert np.allclose(F0 + (1 - F0) * (1 - d) * base, r, rtol=0, atol=1e-5)
            assert np.allclose((1 - F0) * d * trans, t, rtol=0, atol=1e-5)


def test_colours_are_those_of_phyllo_export():
    from phyllo import export

    spec = leaf_spectrum(phyllo.Leaf.preset("soybean-1997"))
    s = spec["adaxial"]
    theirs = export.srgb_colour(s.wavelength_nm, s.reflectance)["srgb_linear"]
    assert np.allclose(srgb_linear(s.wavelength_nm, s.reflectance), theirs, atol=1e-15)


def test_single_glb_path_and_bad_input(tmp_path):
    leaf = phyllo.Leaf.preset("soybean-1997")
    assert export_gltf(leaf, tmp_path / "a.glb") == [str(tmp_path / "a.glb")]
    assert _glb(tmp_path / "a.glb")[0]["materials"][0]["name"] == "a-adaxial"
    for out, kw, start in [
        (tmp_path / "missing" / "x.glb", {}, "invalid output"),
        (tmp_path / "d", {"name": "-x"}, "invalid name"),
        (tmp_path / "a.glb" / "sub", {}, "invalid output directory"),
    ]:
        with pytest.raises(ValueError) as e:
            export_gltf(leaf, out, **kw)
        assert str(e.value).startswith(start) and "\n" not in str(e.value)
    with pytest.raises(ValueError, match="^invalid roughness"):
        materials(leaf_spectrum(leaf), roughness=2.0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.glb"]


def test_cli_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "phyllo.gltf", "--preset", "no-such", "--out", "g"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        check=False,
    )
    assert r.returncode == 2
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "no-such" in lines[0]
    assert list(tmp_path.iterdir()) == []
