#!/usr/bin/env bash
# The test command (README, .ci/run): set up .venv, lint (ruff, configured in
# pyproject.toml), then run the test suite on GRANULAB_TEST_WORKERS pytest-xdist workers
# (default 2: the CI machine's cores; a test file stays on one worker, so its module
# fixtures run once; kernel compiles take turns through the shared kernel cache, so a
# kernel is compiled once however many workers need it).  Files are handed out in
# collection order, the longest first (tests/conftest.py; --no-loadscope-reorder: xdist's
# default reorders them by their number of tests, which put the few-but-long ones last).
# Extra arguments go to pytest (a later "-n 0" runs in one process).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/env.sh"
cd "$root"
export GRANULAB_KERNEL_CACHE="${GRANULAB_KERNEL_CACHE:-$root/.venv/kernel-cache}"
# the suite starts ~200 Python processes (CLI runs, MPI ranks, CUDA-simulator parity,
# study workers): with PYTHONDONTWRITEBYTECODE set, each compiled granulab's ~150 modules
# from source again (0.5-0.7 s a start); their bytecode goes to __pycache__ (git-ignored)
unset PYTHONDONTWRITEBYTECODE
"$root/.venv/bin/ruff" check src tests benchmarks validation
exec "$root/.venv/bin/python" -m pytest -q -n "${GRANULAB_TEST_WORKERS:-2}" --dist loadfile --no-loadscope-reorder \
    --durations=25 "$@"
