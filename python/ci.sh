#!/usr/bin/env bash
# The Python package in CI: a fresh venv with maturin, pytest and numpy, the package
# built and installed from ./python, the Rust reference numbers (examples/python_reference.rs),
# then the pytest suite against the installed package. Prints the wall time of each part.
# Run from anywhere: `bash python/ci.sh` (DRCBF_VENV chooses the venv folder).
set -euo pipefail
cd "$(dirname "$0")/.."
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
venv="${DRCBF_VENV:-$work/venv}"
now() { date +%s.%N; }
since() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }'; }

t=$(now)
python3 -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check maturin pytest numpy
tools=$(since "$t")

t=$(now)
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check ./python
install=$(since "$t")

t=$(now)
cargo run --quiet -p drcbf-python --example python_reference -- "$work/reference"
reference=$(since "$t")

t=$(now)
(cd "$work" && DRCBF_REFERENCE_DIR="$work/reference" "$venv/bin/python" -m pytest "$OLDPWD/python/tests" -q -p no:cacheprovider)
tests=$(since "$t")

echo "python: venv and tools ${tools} s, pip install ./python ${install} s, reference ${reference} s, pytest ${tests} s"
