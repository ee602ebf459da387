#!/usr/bin/env bash
# Sets up mocdqn on a fresh machine (idempotent): a virtualenv in .venv with the CPU
# build of torch installed first (a plain `torch` requirement would pull a multi-GB
# CUDA build), then the package and its test tools.
set -euo pipefail
cd "$(dirname "$0")"
PYTHON=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
    "$PYTHON" -m venv .venv
fi
export PIP_DISABLE_PIP_VERSION_CHECK=1
.venv/bin/python -m pip install -q "torch==2.13.0"
.venv/bin/python -m pip install -q -e ".[dev]"
# morl-baselines: its agents run on mocdqn's environments (tests/envs/test_morl_interop.py) and are the
# benchmarks' peers. Without its pygame and moviepy (pygame would overwrite mo-gymnasium's pygame-ce, moviepy
# pins pillow < 12), which its single-policy agents never import; scipy also makes minecart-v0 available.
.venv/bin/python -m pip install -q --no-deps "morl-baselines==1.3.0"
.venv/bin/python -m pip install -q "wandb>=0.14" "pymoo>=0.6" "scipy>=1.7.3"
# The dashboard's browser tests drive Debian's Chromium (never a downloaded browser).
if [ ! -x /usr/bin/chromium ]; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
        DEBIAN_FRONTEND=noninteractive apt-get update -q >/dev/null
        DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium >/dev/null
    else
        echo "setup: /usr/bin/chromium missing (apt-get install -y chromium as root); the browser tests will be skipped"
    fi
fi
echo "setup: ok ($(.venv/bin/python -c 'import torch, mocdqn; print("mocdqn", mocdqn.__version__, "torch", torch.__version__)'))"
