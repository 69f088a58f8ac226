#!/usr/bin/env bash
# The two installs a new user makes, each in a fresh venv from nothing, each followed by the main
# job run from a folder outside the checkout (so nothing may be found relative to the cwd):
#   1. the README's first command, word for word, in a clean clone of HEAD;
#   2. a wheel built from HEAD, installed non-editable (what `pip install .` or PyPI gives).
# Both install with constraints.txt (the README says so), so they test the versions we pinned.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
points="${AFFORD_SIM_CI_POINTS:-100}"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
export MUJOCO_GL="${MUJOCO_GL:-egl}"

line=$(grep -m1 '^python3 -m venv .venv && ' README.md) || {
  echo "fresh-installs: README.md has no first command starting 'python3 -m venv .venv && '" >&2
  exit 1
}
install=${line%% && afford-sim demo*}
if [ "$install" = "$line" ]; then
  echo "fresh-installs: README's first command does not end with '&& afford-sim demo'" >&2
  exit 1
fi

echo "== 1/2: the README's first command in a clean clone: $install"
git clone -q --no-hardlinks "$root" "$tmp/clone"
start=$SECONDS
(cd "$tmp/clone" && bash -c "$install")
mkdir "$tmp/elsewhere"
(cd "$tmp/elsewhere" && "$tmp/clone/.venv/bin/afford-sim" demo --points "$points" --out out)
test -s "$tmp/elsewhere/out/summary.json"
echo "== 1/2 passed in $((SECONDS - start)) s"

echo "== 2/2: the wheel in a fresh venv"
start=$SECONDS
python3 -m venv "$tmp/wheel-venv"
"$tmp/wheel-venv/bin/python" -m pip install -q --upgrade "pip<27"
(cd "$tmp/clone" && "$tmp/wheel-venv/bin/python" -m pip wheel -q --no-deps -w "$tmp/dist" .)
"$tmp/wheel-venv/bin/python" -m pip install -q -c "$root/constraints.txt" "$tmp"/dist/afford_sim-*.whl
mkdir "$tmp/elsewhere-wheel"
(cd "$tmp/elsewhere-wheel" && "$tmp/wheel-venv/bin/afford-sim" demo --points "$points" --out out)
test -s "$tmp/elsewhere-wheel/out/summary.json"
echo "== 2/2 passed in $((SECONDS - start)) s"
