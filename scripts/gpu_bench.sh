#!/usr/bin/env bash
# The GPU benchmarks as one budgeted run (at most 8 minutes): learner, end-to-end training with 8 and
# 16 synthetic workers, bf16, transport, emulator stack. Figures go to stdout and, when OUT is set, to
# $OUT/gpu_bench.txt and $OUT/gpu_bench.json. Needs a CUDA build of torch in the venv, e.g.
#   TORCH_INDEX_URL=https://download.pytorch.org/whl/cu128 bash scripts/setup.sh
# Options pass through to `bench.py gpu` (see --help); DEVICE=cpu SIZE=tiny tests the script on a CPU.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-.venv/bin/python}
exec "$PYTHON" scripts/bench.py gpu --device "${DEVICE:-cuda}" --size "${SIZE:-full}" ${OUT:+--out "$OUT"} "$@"
