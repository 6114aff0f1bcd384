#!/usr/bin/env bash
# The side-by-side of the UAV baseline CLF-CBF step with other tools (never run in CI).
#
#   bench/peers/run.sh [TRAJECTORY_STATES [UNIFORM_STATES]]     (defaults 3500 4000)
#
# 1. creates a virtual environment (PEERS_VENV, default bench/peers/.venv) and installs
#    from PyPI numpy, scipy, osqp, clarabel, cvxpy, casadi, qpax and cbfpy (with its
#    solver elastiqp); a package that cannot be installed is skipped with a message;
# 2. builds and runs `examples/peer_states.rs`, which writes the states and drcbf's QPs
#    and solutions (bench/peers/out/states.json) and times drcbf's steps;
# 3. runs every peer on the same states (peers.py) and prints the table.
#
# Both 2 and 3 run pinned to one core (PEERS_CORE, default 1) when taskset exists.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
venv=${PEERS_VENV:-$here/.venv}
trajectory=${1:-3500}
uniform=${2:-4000}
out=$here/out
mkdir -p "$out"

if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install -q --upgrade pip
for pkg in numpy scipy osqp clarabel cvxpy casadi qpax cbfpy elastiqp; do
    if ! "$venv/bin/python" -m pip install -q "$pkg" >"$out/pip-$pkg.log" 2>&1; then
        echo "skip: $pkg could not be installed (see $out/pip-$pkg.log)"
    fi
done

pin=()
if command -v taskset >/dev/null; then
    pin=(taskset -c "${PEERS_CORE:-1}")
fi
target=${CARGO_TARGET_DIR:-$root/target}
(cd "$root" && CARGO_TARGET_DIR=$target cargo build --release --example peer_states)
"${pin[@]}" "$target/release/examples/peer_states" --out "$out/states.json" \
    --trajectory "$trajectory" --uniform "$uniform" | tee "$out/drcbf.txt"
cd "$here"
export JAX_PLATFORMS=cpu JAX_ENABLE_X64=1 OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
export XLA_FLAGS=--xla_cpu_multi_thread_eigen=false
"${pin[@]}" "$venv/bin/python" peers.py "$out/states.json" | tee "$out/peers.txt"
