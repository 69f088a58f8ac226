#!/usr/bin/env bash
# Install afford-sim with its test tools into .venv and run every check CI runs:
# lint (ruff), types (mypy), the slow and rendering tests, then the fast default suite
# (which includes the quick real-data tests). Real-data tests skip when ../shared/data/real/ is absent.
set -euo pipefail
cd "$(dirname "$0")/.."
bash .ci/system-deps.sh
[ -d .venv ] || python3 -m venv .venv
. .venv/bin/activate
python -m pip install -q --upgrade "pip<27"
# torch (for the rl extra) first: the CPU build that lies on the machine's disk (a plain
# `pip install torch` downloads a multi-GB CUDA build, which segfaults beside EGL rendering).
# Every package at the version CI tested: constraints.txt.
python -m pip install -q -c constraints.txt torch==2.13.0
python -m pip install -q -c constraints.txt -e '.[dev,bullet,eval,recon,rl,ray]'
export MUJOCO_GL="${MUJOCO_GL:-egl}"
ruff check afford_sim tests validation descriptors envs
mypy afford_sim
# slow, real-data and rendering tests first (exit code 5 = none selected is not a failure),
# then the fast default suite, whose summary line closes the run
pytest -q -m "slow or render" || [ $? -eq 5 ]
# the solids code and the collision-piece refinement have a branch per manifold3d API: run their
# tests on the newest major the bounds admit too (4.x; constraints.txt pins 3.5.5, with which the
# library was built)
new_m3=$(mktemp -d)
python -m pip install -q --no-deps --target "$new_m3" "manifold3d>=4,<5"
PYTHONPATH="$new_m3" python -c "import manifold3d; assert not hasattr(manifold3d, 'FillRule'), 'not 4.x'"
PYTHONPATH="$new_m3" pytest -q -p no:cacheprovider tests/scenes tests/validation/test_tight_pieces.py
rm -rf "$new_m3"
pytest -q
