#!/usr/bin/env bash
# launch/tui-demo.sh: a short real pipeline with the monitor's terminal dashboard (monitor --tui)
# in a detached tmux session; prints the pane as captured a few seconds in, then cleans up.
#
#   launch/tui-demo.sh [--estimators ycoo,luenberger] [--scenario S] [--duration S] [--rate-hz HZ]
#                      [--capture-after S] [--end q|wait] [--cols N] [--rows N] [--run-id R]
#                      [--out DIR] [--bin-dir DIR | --no-build]
#
# The processes start in the launcher's order (launch/ops/src/launcher.rs), but the monitor runs
# in the tmux pane (its stdout and stderr are the pane's terminal) instead of writing to files:
# stale iceoryx2 resources of the run id are removed; the monitor starts with --tui and
# --expect-estimators NAMES; then every estimator (estimator-run --algo A --name N); then the
# emulator with --wait-for-subscribers = estimators + 1. After --capture-after seconds the pane is
# captured (tmux capture-pane -p) and printed between two marker lines. Then, with --end q (the
# default) or --end ctrl-c, that key is sent to the pane: the monitor ends the way SIGINT ends it
# (report written); with --end wait the run goes to its end and the monitor ends by itself. The
# pane is captured once more after the monitor's exit (the summary it prints once the terminal
# is restored), and printed too; the pane's terminal must be restored (alternate screen left,
# canonical mode and echo back on: checked with tmux and stty), else the exit code is 1.
#
# Clean-up on every exit (also on failure or Ctrl-C): a monitor still running gets SIGINT, the
# tmux server of this run (its own socket, `tmux -L tui-demo-RUN`) is killed, the estimators and
# the emulator get SIGTERM (SIGKILL after 5 s), and `pipeline-tool clean --run-id R` removes the
# run's iceoryx2 resources.
#
# Output in out/tui-demo/<run-id>/ (--out): report.json, samples.csv, summary.txt (the
# monitor's), dashboard.txt (the first capture), after.txt (the second), monitor.exit (its exit
# status) and tty-after.txt (stty -a of the pane after it), emulator.json, and LABEL.log +
# LABEL.stdout of the emulator and each estimator.
#
# Exit code: 0 when the dashboard was captured and the monitor wrote its report (exit 0, or 4
# for a run stopped with q); 1 otherwise; 2 for bad arguments or when tmux is missing
# (apt-get install -y tmux).
#
# Arguments (checked before anything is created, built or started; a bad one exits 2):
#   --estimators     1-16 comma-separated ALGO or NAME=ALGO (as launch/run.sh)
#   --scenario       a built-in name or FILE or FILE#NAME      --rate-hz  1..10000 (default 1000)
#   --duration       seconds of radar, > 0 and <= 3600 (default 8)
#   --capture-after  seconds after the emulator's start, > 0 and <= 3600 (default 4)
#   --end            q (default: press q after the capture), ctrl-c, or wait (the run's own end)
#   --cols, --rows   the pane's size, 40..500 and 10..200 (default 132 x 34)
#   --run-id         1-32 characters of [A-Za-z0-9_-] (default tuidemo-PID)
#   --out            a directory (created; must not be an existing file)
#   --bin-dir        where monitor, estimator-run, sensor-emulator and pipeline-tool are (no build)
#   --no-build       use target/release as it is
SCRIPT=tui-demo.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib/prelude.sh"
ESTIMATORS=ycoo,luenberger
SCENARIO=lane_change
DURATION=8
RATE_HZ=1000
CAPTURE_AFTER=4
END=q
COLS=132
ROWS=34
RUN_ID="tuidemo-$$"
OUT=""
BIN_DIR=""
BUILD=1

while [[ $# -gt 0 ]]; do
  case "$1" in
    --no-build) BUILD=0; shift; continue ;;
    -h|--help) usage_from_header; exit 0 ;;
    --estimators|--scenario|--duration|--rate-hz|--capture-after|--end|--cols|--rows|--run-id|\
    --out|--bin-dir)
      need_value "$@" ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
  case "$1" in
    --estimators) check_estimators "$1" "$2"; ESTIMATORS="$2" ;;
    --scenario) check_scenario "$1" "$2"; SCENARIO="$2" ;;
    --duration) check_number "$1" "$2" '>0' 3600; DURATION="$2" ;;
    --rate-hz) check_number "$1" "$2" 1 10000; RATE_HZ="$2" ;;
    --capture-after) check_number "$1" "$2" '>0' 3600; CAPTURE_AFTER="$2" ;;
    --end) check_choice "$1" "$2" 'q|ctrl-c|wait'; END="$2" ;;
    --cols) check_int "$1" "$2" 40 500; COLS="$2" ;;
    --rows) check_int "$1" "$2" 10 200; ROWS="$2" ;;
    --run-id) check_run_id "$1" "$2"; RUN_ID="$2" ;;
    --out) check_out_dir "$1" "$2"; OUT="$2" ;;
    --bin-dir) [[ -d "$2" ]] || die "--bin-dir '$2' is not a directory"; BIN_DIR="$2"; BUILD=0 ;;
  esac
  shift 2
done
check_estimators --estimators "$ESTIMATORS"   # the default too: sets EST_NAMES, EST_ALGOS
command -v tmux >/dev/null || {
  echo "$SCRIPT: tmux is missing (apt-get install -y tmux)" >&2
  exit 2
}

BIN="${BIN_DIR:-${CARGO_TARGET_DIR:-$ROOT/target}/release}"
BINARIES=(monitor estimator-run sensor-emulator pipeline-tool)
OUT="${OUT:-$ROOT/out/tui-demo/$RUN_ID}"
mkdir -p "$OUT"
if [[ $BUILD == 1 ]]; then
  cargo_build release "$OUT/build.log" -p monitor -p estimator-run -p sensor-emulator -p pipeline-ops
fi
need_binaries "$BIN" "${BINARIES[@]}"

SESSION=demo
TM=(tmux -L "tui-demo-$RUN_ID" -f /dev/null)
PIDS=()
pane() { "${TM[@]}" display-message -p -t "$SESSION" "$1" 2>/dev/null; }
pane_dead() { [[ "$(pane '#{pane_dead}')" == 1 ]]; }
monitor_ended() { [[ -s "$OUT/monitor.exit" ]]; }
# wait_monitor SECONDS: true once the pane's shell recorded the monitor's exit status.
wait_monitor() {
  local i
  for (( i = 0; i < $1 * 10; i++ )); do monitor_ended && return 0; sleep 0.1; done
  return 1
}
# wait_pane_dead SECONDS: true once tmux saw the pane's terminal close.
wait_pane_dead() {
  local i
  for (( i = 0; i < $1 * 10; i++ )); do pane_dead && return 0; sleep 0.1; done
  return 1
}
cleanup() {
  local rc=$? p i sock
  trap - EXIT INT TERM
  if "${TM[@]}" has-session -t "$SESSION" 2>/dev/null; then
    if ! monitor_ended; then
      # The pane runs sh, whose child is the monitor.
      for p in $(ps -o pid= --ppid "$(pane '#{pane_pid}')" 2>/dev/null); do
        kill -INT "$p" 2>/dev/null || true
      done
      wait_monitor 5 || true
    fi
    sock="$("${TM[@]}" display-message -p '#{socket_path}' 2>/dev/null || true)"
    "${TM[@]}" kill-server 2>/dev/null || true
    [[ -z "$sock" ]] || rm -f "$sock"
  fi
  for p in "${PIDS[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  for p in "${PIDS[@]}"; do
    for (( i = 0; i < 50; i++ )); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$p" 2>/dev/null || true
    wait "$p" 2>/dev/null || true
  done
  "$BIN/pipeline-tool" clean --run-id "$RUN_ID" >/dev/null 2>&1 \
    || echo "$SCRIPT: pipeline-tool clean --run-id $RUN_ID failed" >&2
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

"$BIN/pipeline-tool" clean --run-id "$RUN_ID" >/dev/null
NAMES="$(IFS=,; echo "${EST_NAMES[*]}")"
MONITOR=("$BIN/monitor" --run-id "$RUN_ID" --out "$OUT" --rate-hz "$RATE_HZ"
  --expect-estimators "$NAMES" --tui)
# The pane runs the monitor, then records the terminal's modes (stty -a on the pane's tty, which
# closes with the pane) and exits with the monitor's status; remain-on-exit keeps the pane (and
# the summary) after it ends.
PANE_CMD="$(printf '%q ' "${MONITOR[@]}"); rc=\$?; stty -a >$(printf '%q' "$OUT/tty-after.txt") 2>&1;"
PANE_CMD+=" echo \$rc >$(printf '%q' "$OUT/monitor.exit"); exit \$rc"
rm -f "$OUT/tty-after.txt" "$OUT/monitor.exit"
"${TM[@]}" new-session -d -s "$SESSION" -x "$COLS" -y "$ROWS" "$PANE_CMD" \
  \; set-option -t "$SESSION" remain-on-exit on
for i in "${!EST_NAMES[@]}"; do
  name="${EST_NAMES[$i]}"
  "$BIN/estimator-run" --algo "${EST_ALGOS[$i]}" --name "$name" --run-id "$RUN_ID" \
    --rate-hz "$RATE_HZ" --scenario "$SCENARIO" --dt 1e-4 --wait waitset \
    >"$OUT/estimator-$name.stdout" 2>"$OUT/estimator-$name.log" &
  PIDS+=("$!")
done
"$BIN/sensor-emulator" --run-id "$RUN_ID" --rate-hz "$RATE_HZ" \
  --wait-for-subscribers "$(( ${#EST_NAMES[@]} + 1 ))" --summary-out "$OUT/emulator.json" \
  --scenario "$SCENARIO" --noise paper --seed 1 --duration "$DURATION" \
  >"$OUT/emulator.stdout" 2>"$OUT/emulator.log" &
EMULATOR=$!
PIDS+=("$EMULATOR")
echo "$SCRIPT: run '$RUN_ID': monitor --tui in tmux (${COLS}x${ROWS}), estimators $NAMES," \
  "emulator $SCENARIO ${DURATION}s at ${RATE_HZ} Hz; capture in ${CAPTURE_AFTER}s" >&2

sleep "$CAPTURE_AFTER"
if monitor_ended; then
  echo "$SCRIPT: the monitor ended before the capture (exit $(cat "$OUT/monitor.exit")):" >&2
  "${TM[@]}" capture-pane -p -t "$SESSION" >&2 || true
  exit 1
fi
"${TM[@]}" capture-pane -p -t "$SESSION" >"$OUT/dashboard.txt"
echo "----- dashboard after ${CAPTURE_AFTER}s (tmux capture-pane -p) -----"
cat "$OUT/dashboard.txt"
echo "----- end of capture -----"

if [[ $END != wait ]]; then
  KEY=q; [[ $END == ctrl-c ]] && KEY=C-c
  "${TM[@]}" send-keys -t "$SESSION" "$KEY"
  wait_monitor 10 || { echo "$SCRIPT: the monitor did not end within 10 s of $END" >&2; exit 1; }
else
  wait "$EMULATOR" || echo "$SCRIPT: the emulator failed (see $OUT/emulator.log)" >&2
  wait_monitor 30 || { echo "$SCRIPT: the monitor did not end within 30 s of the emulator" >&2; exit 1; }
fi
# The pane's shell wrote the monitor's status; tmux has read all of the pane's output once it
# marks the pane dead (its status there may come later: the file is the reference).
STATUS="$(cat "$OUT/monitor.exit")"
wait_pane_dead 2 || true
ALT="$(pane '#{alternate_on}')"
TTY_MODES="$(cat "$OUT/tty-after.txt" 2>/dev/null || true)"
"${TM[@]}" capture-pane -p -t "$SESSION" >"$OUT/after.txt"
echo "----- the pane after the monitor's exit (status $STATUS) -----"
# The pane's trailing blank rows are left out.
awk '{ rows[NR] = $0 } NF { last = NR } END { for (i = 1; i <= last; i++) print rows[i] }' "$OUT/after.txt"
echo "----- end of capture -----"
if [[ "$ALT" != 0 ]]; then
  echo "$SCRIPT: the monitor left its terminal in the alternate screen" >&2
  exit 1
fi
if ! grep -qE '(^|[ ;])icanon([ ;]|$)' <<<"$TTY_MODES" \
  || ! grep -qE '(^|[ ;])echo([ ;]|$)' <<<"$TTY_MODES"; then
  echo "$SCRIPT: the monitor left its terminal in raw mode (stty -a: ${TTY_MODES:-none})" >&2
  exit 1
fi
echo "$SCRIPT: terminal restored (alternate screen off, canonical mode and echo on)" >&2
if [[ ! -s "$OUT/report.json" ]]; then
  echo "$SCRIPT: no report.json in $OUT" >&2
  exit 1
fi
case "$STATUS" in
  0|4) echo "$SCRIPT: monitor exit $STATUS, report $OUT/report.json" >&2 ;;
  *) echo "$SCRIPT: monitor failed (exit $STATUS); output in $OUT" >&2; exit 1 ;;
esac
