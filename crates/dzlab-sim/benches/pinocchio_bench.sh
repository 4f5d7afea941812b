#!/usr/bin/env bash
# Builds and runs the Pinocchio peers of `cargo bench -p dzlab-sim --bench chain`: the C++ program
# (g++ -O3 -march=native against the headers and libraries that `pip install pin` ships) and the
# Python script. Usage: crates/dzlab-sim/benches/pinocchio_bench.sh [VENV]   (default /tmp/pin)
set -euo pipefail
VENV=${1:-/tmp/pin}
ROOT=$(cd "$(dirname "$0")/../../.." && pwd)
[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
"$VENV/bin/python" -c "import pinocchio" 2>/dev/null || "$VENV/bin/pip" install -q pin numpy
# Eigen headers for the C++ build (pip package cmeel-eigen).
[ -d "$("$VENV/bin/python" -c "import cmeel, os; print(os.path.dirname(cmeel.__file__))")/../cmeel.prefix/include/eigen3" ] || "$VENV/bin/pip" install -q cmeel-eigen
PREFIX=$("$VENV/bin/python" -c "import cmeel, os; print(os.path.join(os.path.dirname(cmeel.__file__), '..', 'cmeel.prefix'))")
PREFIX=$(cd "$PREFIX" && pwd)
OUT=${TMPDIR:-/tmp}/pinocchio_bench
g++ -std=c++17 -O3 -march=native -DNDEBUG -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_FUSION_INVOKE_MAX_ARITY=12 \
  -I"$PREFIX/include" -I"$PREFIX/include/eigen3" "$ROOT/crates/dzlab-sim/benches/pinocchio_bench.cpp" -o "$OUT" \
  -L"$PREFIX/lib" -Wl,-rpath,"$PREFIX/lib" -lpinocchio_default -lboost_serialization -w -fmax-errors=1
for m in mh24_class iiwa14_class; do
  "$VENV/bin/python" -c "import pinocchio as pin, sys; pin.buildModelFromUrdf(sys.argv[1]).saveToText(sys.argv[2])" \
    "$ROOT/models/$m.urdf" "$(dirname "$OUT")/$m.txt"
done
"$OUT" "$(dirname "$OUT")"
"$VENV/bin/python" "$ROOT/crates/dzlab-sim/benches/pinocchio_bench.py"
