#!/usr/bin/env bash
# launch/tui-demo.sh: `launch/run.sh --tui` in a detached tmux pane: prints the monitor's dashboard
# as captured a few seconds into the run, then presses q (or waits for the run's end) and prints
# the pane after, with the summary the monitor prints once the terminal is restored.
#
#   launch/tui-demo.sh [--capture-after S] [--end q|ctrl-c|wait] [--cols N] [--rows N]
#                      [any launch/run.sh flag: --estimators, --scenario, --duration, --run-id,
#                       --out, --no-build, --profile, --config ...]
#
# Everything but its own four flags goes to launch/run.sh, after this script's defaults for it:
# --duration 8, --run-id tuidemo-PID, --out out/tui-demo/<run-id> (a flag given overrides them;
# --out must be where the run writes, not a pipeline file's out_dir). run.sh builds (unless
# --no-build) and pipeline-launch checks the run.sh flags first (`run.sh --check-only`), so a bad
# one exits 2 before tmux starts or anything is created. The pane (`tmux -L tui-demo-RUN`,
# COLS x ROWS) runs run.sh --no-build --tui: the launcher's start order, the monitor
# on the pane's terminal, every other process logging to its files. --capture-after seconds after
# the emulator's start the pane is captured (tmux capture-pane -p) and printed between two marker
# lines. Then, with --end q (the default) or --end ctrl-c, that key is sent: the monitor writes its
# report and the launcher stops the emulator and the estimators (exit 1, "the dashboard was
# quit"); with --end wait the run goes to its end (exit 0). The pane is captured once more
# after run.sh's exit and printed; the pane's terminal must be restored (alternate screen left,
# canonical mode and echo back on: checked with tmux and stty), else the exit code is 1.
#
# Clean-up on every exit (also on failure or Ctrl-C): a launcher still running in the pane gets
# SIGTERM (it stops its processes and removes the run's iceoryx2 resources), then the tmux server
# of this run is killed.
#
# Output in the run's out directory: run.sh's (report.json, samples.csv, summary.txt,
# emulator.json, LABEL.log + LABEL.stdout of the emulator and each estimator, launcher.log), and
# dashboard.txt (the first capture), after.txt (the second), run.exit (run.sh's exit status) and
# tty-after.txt (stty -a of the pane after it).
#
# Exit code: 0 when the dashboard was captured, the report written and the run ended as --end
# says; 1 otherwise; 2 for bad arguments or when tmux is missing (apt-get install -y tmux).
#
# Arguments (checked before anything is created, built or started; a bad one exits 2):
#   --capture-after  seconds after the emulator's start, > 0 and <= 3600 (default 4)
#   --end            q (default: press q after the capture), ctrl-c, or wait (the run's own end)
#   --cols, --rows   the pane's size, 40..500 and 10..200 (default 132 x 34)
#   the rest         as launch/run.sh --help says
SCRIPT=tui-demo.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib/prelude.sh"
CAPTURE_AFTER=4
END=q
COLS=132
ROWS=34
RUN_ID="tuidemo-$$"
OUT=""
RUN_SH=()

while [[ $# -gt 0 ]]; do
  case "$1" in
    -h|--help) usage_from_header; exit 0 ;;
    --capture-after|--end|--cols|--rows) need_value "$@" ;;
    # run.sh checks these; the demo needs to know where the run writes.
    --run-id|--out)
      [[ $# -ge 2 ]] || { RUN_SH+=("$1"); shift; continue; }
      [[ $1 == --run-id ]] && RUN_ID="$2" || OUT="$2"
      RUN_SH+=("$1" "$2"); shift 2; continue ;;
    *) RUN_SH+=("$1"); shift; continue ;;
  esac
  case "$1" in
    --capture-after) check_number "$1" "$2" '>0' 3600; CAPTURE_AFTER="$2" ;;
    --end) check_choice "$1" "$2" 'q|ctrl-c|wait'; END="$2" ;;
    --cols) check_int "$1" "$2" 40 500; COLS="$2" ;;
    --rows) check_int "$1" "$2" 10 200; ROWS="$2" ;;
  esac
  shift 2
done
DEFAULTS=(--duration 8 --run-id "$RUN_ID")
[[ -n "$OUT" ]] || DEFAULTS+=(--out "$ROOT/out/tui-demo/$RUN_ID")
RUN=(bash "$ROOT/launch/run.sh" "${DEFAULTS[@]}" "${RUN_SH[@]}")
check_with "${RUN[@]}" --check-only
command -v tmux >/dev/null || die "tmux is missing (apt-get install -y tmux)"
OUT="${OUT:-$ROOT/out/tui-demo/$RUN_ID}"
mkdir -p "$OUT"
rm -f "$OUT/emulator.log" "$OUT/run.exit" "$OUT/tty-after.txt"

SESSION=demo
TM=(tmux -L "tui-demo-$RUN_ID" -f /dev/null)
pane() { "${TM[@]}" display-message -p -t "$SESSION" "$1" 2>/dev/null; }
run_ended() { [[ -s "$OUT/run.exit" ]]; }
# wait_for SECONDS TEST...: true once TEST holds (checked every 0.1 s).
wait_for() {
  local i n=$(( $1 * 10 )); shift
  for (( i = 0; i < n; i++ )); do "$@" && return 0; sleep 0.1; done
  return 1
}
emulator_started() { [[ -e "$OUT/emulator.log" ]] || run_ended; }
pane_dead() { [[ "$(pane '#{pane_dead}')" == 1 ]]; }
cleanup() {
  local rc=$? p sock
  trap - EXIT INT TERM
  if "${TM[@]}" has-session -t "$SESSION" 2>/dev/null; then
    if ! run_ended; then
      # The pane runs sh, whose child is run.sh exec'd into pipeline-launch.
      for p in $(ps -o pid= --ppid "$(pane '#{pane_pid}')" 2>/dev/null); do
        kill -TERM "$p" 2>/dev/null || true
      done
      wait_for 15 run_ended || echo "$SCRIPT: the launcher did not end within 15 s of SIGTERM" >&2
    fi
    sock="$("${TM[@]}" display-message -p '#{socket_path}' 2>/dev/null || true)"
    "${TM[@]}" kill-server 2>/dev/null || true
    [[ -z "$sock" ]] || rm -f "$sock"
  fi
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# The pane runs run.sh --tui, then records the terminal's modes (stty -a on the pane's tty, which
# closes with the pane) and run.sh's status; remain-on-exit keeps the pane (and the summary).
PANE_CMD="$(printf '%q ' "${RUN[@]}" --no-build --tui); rc=\$?; stty -a >$(printf '%q' "$OUT/tty-after.txt") 2>&1;"
PANE_CMD+=" echo \$rc >$(printf '%q' "$OUT/run.exit"); exit \$rc"
"${TM[@]}" new-session -d -s "$SESSION" -x "$COLS" -y "$ROWS" "$PANE_CMD" \
  \; set-option -t "$SESSION" remain-on-exit on
echo "$SCRIPT: run '$RUN_ID': launch/run.sh --tui in tmux (${COLS}x${ROWS}), output in $OUT;" \
  "capture ${CAPTURE_AFTER}s after the emulator's start" >&2
wait_for 900 emulator_started || { echo "$SCRIPT: the emulator did not start" >&2; exit 1; }
sleep "$CAPTURE_AFTER"
if run_ended; then
  echo "$SCRIPT: run.sh ended before the capture (exit $(cat "$OUT/run.exit")):" >&2
  "${TM[@]}" capture-pane -p -S - -t "$SESSION" >&2 || true
  exit 1
fi
"${TM[@]}" capture-pane -p -t "$SESSION" >"$OUT/dashboard.txt"
echo "----- dashboard after ${CAPTURE_AFTER}s (tmux capture-pane -p) -----"
cat "$OUT/dashboard.txt"
echo "----- end of capture -----"

if [[ $END != wait ]]; then
  KEY=q; [[ $END == ctrl-c ]] && KEY=C-c
  "${TM[@]}" send-keys -t "$SESSION" "$KEY"
  wait_for 30 run_ended || { echo "$SCRIPT: run.sh did not end within 30 s of $END" >&2; exit 1; }
else
  wait_for 90000 run_ended || { echo "$SCRIPT: run.sh did not end" >&2; exit 1; }
fi
STATUS="$(cat "$OUT/run.exit")"
wait_for 2 pane_dead || true
ALT="$(pane '#{alternate_on}')"
TTY_MODES="$(cat "$OUT/tty-after.txt" 2>/dev/null || true)"
# The whole pane with its history: the summary and the launcher's last lines may have scrolled.
"${TM[@]}" capture-pane -p -J -S - -t "$SESSION" >"$OUT/after.txt"
echo "----- the pane after run.sh's exit (status $STATUS) -----"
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
# A key before the end stops the run (exit 1, said by the launcher); after it, the run is whole.
if [[ $STATUS == 0 ]] \
  || { [[ $END != wait && $STATUS == 1 ]] && grep -q 'the dashboard was quit' "$OUT/after.txt"; }; then
  echo "$SCRIPT: run.sh exit $STATUS, report $OUT/report.json" >&2
else
  echo "$SCRIPT: run.sh failed (exit $STATUS); output in $OUT" >&2
  exit 1
fi
