#!/usr/bin/env bash
# Create (or update) the project's virtual environment in .venv and install sonic-rgc into it.
#
# torch is installed first and explicitly, because an unpinned `torch` from PyPI on Linux is a
# multi-GB CUDA build. Defaults: `torch==2.13.0` (on the project's CPU machines this is a CPU wheel
# served from local disk). Override for your hardware, for example:
#   TORCH_SPEC="torch==2.13.0" TORCH_INDEX_URL=https://download.pytorch.org/whl/cpu   bash scripts/setup.sh
#   TORCH_SPEC="torch==2.13.0" TORCH_INDEX_URL=https://download.pytorch.org/whl/cu128 bash scripts/setup.sh
# EXTRAS selects the optional extras (default "test"; e.g. EXTRAS=test,ray for the Ray launcher).
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
PYTHON=${PYTHON:-python3}
TORCH_SPEC=${TORCH_SPEC:-torch==2.13.0}
EXTRAS=${EXTRAS:-test}

if [ ! -x "$VENV/bin/python" ]; then
    "$PYTHON" -m venv "$VENV"
fi
PIP=("$VENV/bin/python" -m pip --disable-pip-version-check -q)
if ! "$VENV/bin/python" -c "import torch" 2>/dev/null; then
    echo "[setup] installing $TORCH_SPEC ${TORCH_INDEX_URL:+from $TORCH_INDEX_URL}"
    "${PIP[@]}" install "$TORCH_SPEC" ${TORCH_INDEX_URL:+--index-url "$TORCH_INDEX_URL"}
fi
echo "[setup] installing sonic-rgc[$EXTRAS] into $VENV"
"${PIP[@]}" install -e ".[$EXTRAS]"
echo "[setup] done: $("$VENV/bin/python" -c 'import torch; print("torch", torch.__version__, "cuda" if torch.cuda.is_available() else "cpu")')"
