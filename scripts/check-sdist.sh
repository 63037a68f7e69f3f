#!/usr/bin/env bash
# The sdist builds the same wheel: builds the wheel and the sdist (scripts/wheel.sh
# --sdist), then a wheel from the unpacked sdist in a temporary directory through its
# PEP 517 backend (pip wheel, compiling the whole workspace: about 6 minutes on 2
# cores, so ./test.sh does not run it), and compares the two: the same files, the
# same Python files and metadata byte for byte (the compiled files differ only in
# the build paths they embed), and the sdist's wheel installs and runs `phyllo` and
# `import phyllo` in a fresh environment.
set -euo pipefail
cd "$(dirname "$0")/.."
mapfile -t built < <(scripts/wheel.sh --sdist)
wheel=$(printf '%s\n' "${built[@]}" | grep '\.whl$')
sdist=$(printf '%s\n' "${built[@]}" | grep '\.tar\.gz$')
work=$(mktemp -d "${TMPDIR:-/tmp}/phyllo-sdist.XXXXXX")
trap 'rm -rf "$work"' EXIT
tar -xzf "$sdist" -C "$work"
start=$SECONDS
.venv/bin/python -m pip wheel --quiet --no-deps --no-build-isolation -w "$work/wheels" \
  "$work"/phyllo-*/
echo "check-sdist: wheel from the sdist in $((SECONDS - start)) s"
.venv/bin/python - "$wheel" "$work"/wheels/phyllo-*.whl <<'PY'
import sys
import zipfile

a, b = (zipfile.ZipFile(p) for p in sys.argv[1:3])
names_a, names_b = sorted(a.namelist()), sorted(b.namelist())
assert names_a == names_b, f"different files: {set(names_a) ^ set(names_b)}"
compiled = (".so", "RECORD", "/scripts/phyllo", ".cyclonedx.json")
for name in names_a:
    if not name.endswith(compiled):
        assert a.read(name) == b.read(name), f"{name} differs"
print(f"check-sdist: the same {len(names_a)} files")
PY
.venv/bin/uv venv --quiet --python .venv/bin/python "$work/venv"
.venv/bin/uv pip install --quiet --python "$work/venv/bin/python" "$work"/wheels/phyllo-*.whl
"$work/venv/bin/phyllo" --version
"$work/venv/bin/phyllo" spectrum --preset soybean-1997 --wavelengths 550 --estimator exact >/dev/null
"$work/venv/bin/python" -c "import phyllo; print('check-sdist: import phyllo', phyllo.__version__)"
