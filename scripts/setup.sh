#!/usr/bin/env bash
# Installs sgunet and its dependencies on a fresh machine (idempotent).
set -euo pipefail
cd "$(dirname "$0")/.."
# CHOLMOD (fast sparse Cholesky) needs SuiteSparse headers; without them the solver falls back to SciPy.
if command -v apt-get >/dev/null && [ "$(id -u)" = 0 ] && ! dpkg -s libsuitesparse-dev >/dev/null 2>&1; then
  apt-get install -y -q libsuitesparse-dev libopenblas0-pthread >/dev/null 2>&1 || \
    { apt-get update -q >/dev/null 2>&1 && apt-get install -y -q libsuitesparse-dev libopenblas0-pthread >/dev/null 2>&1; } || \
    echo "setup: SuiteSparse not installed; the FEA solver will use SciPy's SuperLU"
fi
python3 -m pip install -q torch==2.13.0
extras="test"
if dpkg -s libsuitesparse-dev >/dev/null 2>&1; then extras="test,cholmod"; fi
python3 -m pip install -q -e ".[${extras}]" || python3 -m pip install -q -e ".[test]"
