#!/usr/bin/env bash
# bench/peers/live.sh: the real-time pipeline with a FilterPy estimator process (live_peer.py,
# iceoryx2 Python bindings) beside Rust estimators; prints the monitor's summary, in which the
# peer appears like any other estimator (algorithm "other").
#
#   bench/peers/live.sh [--scenario lane_change] [--rate-hz 100] [--noise-std 0.1]
#                       [--estimators ekf,ycoo-robust] [--duration S]
#                       [--kind ekf|imm]         # the Python peer's filter
#
# Runs through pipeline-launch (the launcher of launch/run.sh), the peer as an extra process:
# stale resources removed, monitor, Rust estimators, the Python peer, then the emulator waiting
# for every estimator and the monitor to subscribe; clean-up of the run even on failure. Output
# in target/peers/live/<run-id>/ (report.json, samples.csv, LABEL.log per process).
# Exit code: 0 complete report and every process ended cleanly, 1 otherwise, 2 bad arguments.
#
# Arguments (all checked before anything is created, installed or started; the build comes
# first, its log in a temporary file, then `pipeline-launch --check-only` checks the run's
# flags: --scenario, --estimators (1-15 ALGO or NAME=ALGO, unique, not the peer's name
# filterpy-KIND), --rate-hz, --noise-std, --duration). This script checks its own:
#   --kind  ekf|imm (the peer's filter)          --rate-hz HZ  1..10000
#   --noise-std SIGMA  0..100 m (radar and peer) --duration S  > 0 and <= 86400
# Needs python3 with venv and pip reaching PyPI (filterpy 2.0.0, numpy, iceoryx2 0.10.0 go into
# target/peers-venv, or PEERS_VENV), and cargo.
SCRIPT=live.sh
source "$(dirname "${BASH_SOURCE[0]}")/../../launch/lib/prelude.sh"
SCENARIO=lane_change; RATE_HZ=100; SIGMA=0.1; ESTIMATORS=ekf,ycoo-robust; KIND=ekf; DURATION=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    -h|--help) usage_from_header; exit 0 ;;
    --scenario|--rate-hz|--noise-std|--estimators|--kind|--duration) need_value "$@" ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
  case "$1" in
    --scenario) SCENARIO="$2" ;;
    --rate-hz) check_number "$1" "$2" 1 10000; RATE_HZ="$2" ;;
    --noise-std) check_number "$1" "$2" 0 100; SIGMA="$2" ;;
    --estimators) ESTIMATORS="$2" ;;
    --kind) check_choice "$1" "$2" 'ekf|imm'; KIND="$2" ;;
    --duration) check_number "$1" "$2" '>0' 86400; DURATION="$2" ;;
  esac
  shift 2
done
PEER="filterpy-$KIND"
command -v python3 >/dev/null || { echo "$SCRIPT: python3 is needed (docs/requirements.md)" >&2; exit 1; }
BIN="${CARGO_TARGET_DIR:-$ROOT/target}/release"
RUN_ID="peers-$$"
OUT="$ROOT/target/peers/live/$RUN_ID"
BUILD_LOG="$(mktemp "${TMPDIR:-/tmp}/live-sh-build.XXXXXX")"
cargo_build_workspace release "$BUILD_LOG"
rm -f "$BUILD_LOG"
need_binaries "$BIN" estimator-run sensor-emulator monitor pipeline-launch
DUR=(); [[ -n "$DURATION" ]] && DUR=(--duration "$DURATION")
# The run's flags, the peer's name among the estimators' (one of the run's estimator slots).
check_with "$BIN/pipeline-launch" --check-only --run-id "$RUN_ID" --out "$OUT" --no-pin \
  --scenario "$SCENARIO" --estimators "$ESTIMATORS" "${DUR[@]}" --rate-hz "$RATE_HZ" \
  --noise-std "$SIGMA" --peer-name "$PEER" -- true
mkdir -p "$OUT"
VENV="${PEERS_VENV:-$ROOT/target/peers-venv}"
[[ -x "$VENV/bin/python" ]] || python3 -m venv "$VENV"
"$VENV/bin/pip" install -q "filterpy==2.0.0" numpy "iceoryx2==0.10.0"
# The one launcher (as launch/run.sh) with the Python peer as an extra estimator process; the
# Rust estimators assume the peer's measurement sigma. Nothing is pinned (the peer is not).
exec "$BIN/pipeline-launch" --run-id "$RUN_ID" --out "$OUT" --bin-dir "$BIN" --no-pin \
  --scenario "$SCENARIO" --estimators "$ESTIMATORS" "${DUR[@]}" --rate-hz "$RATE_HZ" \
  --noise-std "$SIGMA" --seed 1 --meas-sigma "$SIGMA" --peer-name "$PEER" \
  -- "$VENV/bin/python" "$ROOT/bench/peers/live_peer.py" --run-id "$RUN_ID" --kind "$KIND" \
  --rate-hz "$RATE_HZ" --sigma "$SIGMA"
