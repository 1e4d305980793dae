#!/usr/bin/env bash
# launch/test-python.sh: the Python package's tests (estimator/ycoo-tracker, docs/python.md).
# Builds the wheel and installs it the way a user does (`pip install ./estimator/ycoo-tracker`,
# maturin as the PEP 517 backend) into a venv, beside stonesoup 1.9.1 and pytest, then runs
# pytest on estimator/ycoo-tracker/tests with ARGS.
#
#   launch/test-python.sh [PYTEST ARGUMENTS...]      e.g. launch/test-python.sh -k stonesoup
#
# The venv is target/py-venv (PY_VENV), the crate builds in target/ycoo-tracker. The tests run
# the workspace's target/release/estimator (launch/test.sh builds it; missing, they build it).
# Needs python3 3.10 or later with venv and pip reaching PyPI, and cargo. Without them it says
# what is missing and exits 1 under CI=true; elsewhere it says so and exits 0 (skipped, loudly).
SCRIPT=test-python.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib/prelude.sh"
for a in "$@"; do
  case "$a" in
    -h|--help) usage_from_header; exit 0 ;;
    "") die "an argument is empty (quote the pytest filter or drop it)" ;;
  esac
done
cd "$ROOT"
VENV=${PY_VENV:-target/py-venv}

missing() {
  if [[ "${CI:-}" == "true" ]]; then
    echo "$SCRIPT: $1: the Python package's tests cannot run (CI=true: failing)" >&2
    exit 1
  fi
  echo "$SCRIPT: $1: the Python package's tests are SKIPPED (docs/requirements.md)" >&2
  exit 0
}

command -v python3 >/dev/null || missing "python3 not found"
python3 -c 'import sys; sys.exit(sys.version_info < (3, 10))' \
  || missing "python3 is $(python3 -V 2>&1), 3.10 or later is needed"
command -v cargo >/dev/null || missing "cargo not found"
if [[ ! -x "$VENV/bin/python" ]]; then
  python3 -m venv "$VENV" 2>/dev/null \
    || { rm -rf "$VENV"; missing "python3 -m venv failed (Debian/Ubuntu: apt-get install python3-venv)"; }
fi
"$VENV/bin/python" -m pip --version >/dev/null 2>&1 || missing "pip is missing in $VENV"
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check \
    "stonesoup==1.9.1" "pytest>=8,<10" \
  || missing "pip could not install stonesoup 1.9.1 and pytest from PyPI"
# The package itself, rebuilt from this tree every time (pip does not cache a local folder's
# wheel); its dependencies are in place above.
CARGO_TARGET_DIR="$ROOT/target/ycoo-tracker" "$VENV/bin/python" -m pip install --quiet \
    --disable-pip-version-check --no-deps --force-reinstall ./estimator/ycoo-tracker
"$VENV/bin/python" -m pytest -q -p no:cacheprovider estimator/ycoo-tracker/tests "$@"
