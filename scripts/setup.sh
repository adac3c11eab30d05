#!/usr/bin/env bash
# Set up the workspace on this machine: a virtual environment from the pinned
# requirements, then a colcon build of src/. Idempotent: pip runs only when the
# requirements changed; colcon rebuilds every time (a few seconds).
#
#   scripts/setup.sh          runtime requirements
#   scripts/setup.sh --test   runtime + test/benchmark requirements
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

want_test=0
[ "${1:-}" = "--test" ] && want_test=1

pick_python() {
  for cand in "${PYTHON:-}" python3.11 python3.12 python3; do
    [ -n "$cand" ] || continue
    if command -v "$cand" >/dev/null 2>&1 &&
       "$cand" -c 'import sys; sys.exit(0 if sys.version_info[:2] in ((3, 11), (3, 12)) else 1)'; then
      echo "$cand"; return 0
    fi
  done
  echo "setup: need Python 3.11 or 3.12 (the ROS 2 Jazzy wheels are built for them)" >&2
  return 1
}

if [ ! -x .venv/bin/python ]; then
  py="$(pick_python)"
  echo "setup: creating .venv with $py"
  "$py" -m venv .venv
fi

reqs=(requirements.txt)
[ "$want_test" = 1 ] && reqs+=(requirements-test.txt)
stamp=".venv/.cea_arm_requirements"
digest="$(cat "${reqs[@]}" | sha256sum | cut -d' ' -f1)"
if [ ! -f "$stamp" ] || ! grep -qx "$digest" "$stamp"; then
  echo "setup: installing ${reqs[*]} into .venv"
  args=()
  for r in "${reqs[@]}"; do args+=(-r "$r"); done
  .venv/bin/python -m pip install --disable-pip-version-check -q "${args[@]}"
  echo "$digest" >> "$stamp"
fi

echo "setup: colcon build"
.venv/bin/colcon --log-base log build --base-paths src --build-base build --install-base install \
  --event-handlers console_cohesion- summary- >log_colcon_build.txt 2>&1 || {
  cat log_colcon_build.txt >&2; echo "setup: colcon build failed" >&2; exit 1; }
rm -f log_colcon_build.txt
# Interface packages PyPI lacks (control_msgs, tf2_msgs), generated and compiled from
# interfaces/ without CMake; skipped when unchanged, or when a ROS install provides them.
.venv/bin/python scripts/build_interfaces.py install/interfaces build/interfaces
# Byte-compile the install space as an install normally is: where PYTHONDONTWRITEBYTECODE
# is set, setuptools skips it, and every node start would compile its modules from source.
.venv/bin/python -m compileall -q -j 0 install >/dev/null
# Compile the model's numba kernels into their on-disk cache (a fresh install makes it stale).
( source "$ROOT/scripts/env.sh" && python -m cea_arm_model.warmup )
echo "setup: done"
