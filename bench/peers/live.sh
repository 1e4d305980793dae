#!/usr/bin/env bash
# bench/peers/live.sh: the real-time pipeline with a FilterPy estimator process (live_peer.py,
# iceoryx2 Python bindings) beside Rust estimators; prints the monitor's summary, in which the
# peer appears like any other estimator (algorithm "other").
#
#   bench/peers/live.sh [--scenario lane_change] [--rate-hz 100] [--noise-std 0.1]
#                       [--estimators ekf,ycoo-robust] [--kind ekf|imm] [--duration S]
#
# Start order as launch/run.sh: stale resources removed, monitor, Rust estimators, the Python
# peer, then the emulator waiting for every estimator and the monitor to subscribe. Output in
# target/peers/live/<run-id>/ (report.json, samples.csv, logs, build.log). Exit code: the
# monitor's (0 = complete report), 1 if a process failed, 2 for bad arguments.
#
# Arguments (all checked before anything is created, installed, built or started):
#   --scenario S     a built-in name or FILE or FILE#NAME     --kind  ekf|imm
#   --rate-hz HZ     1..10000                    --noise-std SIGMA  0..100 m (radar and peer)
#   --estimators     1-15 comma-separated ALGO or NAME=ALGO (ycoo, ycoo-robust, luenberger, ekf,
#                    imm), names 1-31 bytes of [A-Za-z0-9_.-], unique, not the peer's
#                    filterpy-KIND
#   --duration S     > 0 and <= 86400 (default: the scenario's)
# Needs python3 with venv and pip reaching PyPI (filterpy 2.0.0, numpy, iceoryx2 0.10.0 go into
# target/peers-venv, or PEERS_VENV), and cargo.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
SCRIPT=live.sh
source "$ROOT/launch/lib/args.sh"
source "$ROOT/launch/lib/build.sh"
SCENARIO=lane_change; RATE_HZ=100; SIGMA=0.1; ESTIMATORS=ekf,ycoo-robust; KIND=ekf; DURATION=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    -h|--help) usage_from_header; exit 0 ;;
    --scenario|--rate-hz|--noise-std|--estimators|--kind|--duration) need_value "$@" ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
  case "$1" in
    --scenario) check_scenario "$1" "$2"; SCENARIO="$2" ;;
    --rate-hz) check_number "$1" "$2" 1 10000; RATE_HZ="$2" ;;
    --noise-std) check_number "$1" "$2" 0 100; SIGMA="$2" ;;
    --estimators) ESTIMATORS="$2" ;;
    --kind) check_choice "$1" "$2" 'ekf|imm'; KIND="$2" ;;
    --duration) check_number "$1" "$2" '>0' 86400; DURATION="$2" ;;
  esac
  shift 2
done
PEER="filterpy-$KIND"
# One slot of the run's MAX_ESTIMATORS is the peer's.
check_estimators --estimators "$ESTIMATORS" $(( MAX_ESTIMATORS - 1 ))
for n in "${EST_NAMES[@]}"; do
  [[ "$n" != "$PEER" ]] || die "--estimators: the name '$PEER' is the Python peer's"
done
command -v python3 >/dev/null || { echo "$SCRIPT: python3 is needed (docs/requirements.md)" >&2; exit 1; }
BIN="${CARGO_TARGET_DIR:-$ROOT/target}/release"
RUN_ID="peers-$$"
OUT="$ROOT/target/peers/live/$RUN_ID"
mkdir -p "$OUT"
VENV="${PEERS_VENV:-$ROOT/target/peers-venv}"
[[ -x "$VENV/bin/python" ]] || python3 -m venv "$VENV"
"$VENV/bin/pip" install -q "filterpy==2.0.0" numpy "iceoryx2==0.10.0"
cargo_build release "$OUT/build.log" -p estimator-run -p sensor-emulator -p monitor -p pipeline-ops
need_binaries "$BIN" estimator-run sensor-emulator monitor pipeline-tool
EXPECT="$(IFS=','; echo "${EST_NAMES[*]}"),$PEER"
PIDS=()
cleanup() {
  for p in "${PIDS[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  for p in "${PIDS[@]}"; do
    for _ in $(seq 50); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$p" 2>/dev/null || true
  done
  "$BIN/pipeline-tool" clean --run-id "$RUN_ID" >/dev/null 2>&1 || true
}
trap cleanup EXIT

"$BIN/pipeline-tool" clean --run-id "$RUN_ID" >/dev/null
"$BIN/monitor" --run-id "$RUN_ID" --out "$OUT" --expect-estimators "$EXPECT" --rate-hz "$RATE_HZ" \
  >"$OUT/monitor.stdout" 2>"$OUT/monitor.log" &
MON=$!; PIDS+=("$MON")
EST=()
for i in "${!EST_NAMES[@]}"; do
  "$BIN/estimator-run" --algo "${EST_ALGOS[$i]}" --name "${EST_NAMES[$i]}" --run-id "$RUN_ID" \
    --scenario "$SCENARIO" --rate-hz "$RATE_HZ" --meas-sigma "$SIGMA" \
    >"$OUT/estimator-${EST_NAMES[$i]}.log" 2>&1 &
  EST+=($!); PIDS+=($!)
done
"$VENV/bin/python" "$ROOT/bench/peers/live_peer.py" --run-id "$RUN_ID" --kind "$KIND" \
  --rate-hz "$RATE_HZ" --sigma "$SIGMA" >"$OUT/estimator-$PEER.log" 2>&1 &
EST+=($!); PIDS+=($!)
DUR=(); [[ -n "$DURATION" ]] && DUR=(--duration "$DURATION")
"$BIN/sensor-emulator" --run-id "$RUN_ID" --scenario "$SCENARIO" --noise-std "$SIGMA" --seed 1 \
  --rate-hz "$RATE_HZ" "${DUR[@]}" --wait-for-subscribers $(( ${#EST[@]} + 1 )) \
  --summary-out "$OUT/emulator.json" >"$OUT/emulator.stdout" 2>"$OUT/emulator.log" &
EMU=$!; PIDS+=("$EMU")
EMU_RC=0; wait "$EMU" || EMU_RC=$?
for _ in $(seq 300); do kill -0 "$MON" 2>/dev/null || break; sleep 0.1; done
kill -0 "$MON" 2>/dev/null && kill -TERM "$MON"
MON_RC=0; wait "$MON" || MON_RC=$?
for p in "${EST[@]}"; do kill -TERM "$p" 2>/dev/null || true; wait "$p" 2>/dev/null || true; done
PIDS=()
cat "$OUT/monitor.stdout"
echo "live.sh: output in $OUT" >&2
if [[ $EMU_RC != 0 ]]; then echo "live.sh: emulator failed:" >&2; cat "$OUT/emulator.log" >&2; exit 1; fi
exit "$MON_RC"
