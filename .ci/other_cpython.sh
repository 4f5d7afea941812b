#!/usr/bin/env bash
# Issue 27: the abi3 wheel (cp39-abi3) installs and runs on other CPythons of this machine: the
# oldest it claims (3.9) and the newest there is (3.13), from pyenv's versions (the machine image
# has pyenv with 3.6-3.13) or python3.X on PATH. A fresh venv each, the wheel with numpy from the
# registry, one short run whose metrics must equal the test venv's. None present: says so.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
wheel=$(ls target/wheels/dzlab-*-cp39-abi3-*.whl)
own=$(target/venv/bin/python -c 'import sys; print("%d.%d" % sys.version_info[:2])')
probe='import json, dzlab; print(json.dumps(dzlab.load("scenarios/ffsgr_rasmc.toml", set={"duration": 0.2}).run().metrics, sort_keys=True))'
want=$(target/venv/bin/python -c "$probe")
found=0
pyenv_root=$(pyenv root 2>/dev/null || echo "$HOME/.pyenv")
for v in 9 13; do
  py=""
  for c in "$pyenv_root"/versions/3.$v.*/bin/python3 /usr/bin/python3.$v /usr/local/bin/python3.$v; do
    [ -x "$c" ] && { py=$c; break; }
  done
  [ -n "$py" ] || continue
  [ "3.$v" != "$own" ] || continue
  found=$((found + 1))
  venv="target/venv-cpython3.$v"
  rm -rf "$venv"
  "$py" -m venv "$venv"
  "$venv/bin/pip" install -q --disable-pip-version-check "$wheel"
  got=$("$venv/bin/python" -c "$probe")
  [ "$got" = "$want" ] || { echo "CPython 3.$v: the wheel's run differs from CPython $own's"; exit 1; }
  echo "CPython $("$venv/bin/python" -c 'import platform; print(platform.python_version())') ($py): $(basename "$wheel") installs and runs, the same metrics as on CPython $own"
done
[ "$found" -gt 0 ] || echo "no CPython 3.9 or 3.13 on this machine (pyenv's versions, python3.X on PATH): the abi3 wheel's second interpreter is not tried"
