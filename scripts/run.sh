#!/usr/bin/env bash
# The main job (README): set up .venv, then `granulab run` (default: the embedded case).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/env.sh"
export GRANULAB_KERNEL_CACHE="${GRANULAB_KERNEL_CACHE:-$root/.venv/kernel-cache}"
exec "$root/.venv/bin/granulab" run "$@"
