#!/usr/bin/env bash
# launch/soak.sh: a long pipeline run with planned estimator swaps, injected crashes and injected
# bad samples, judged at the end (the `soak` supervisor of the pipeline-ops package does the work).
#
#   launch/soak.sh [--minutes M] [--swap-every S] [--estimators ekf,ycoo] [--run-id R] [--out DIR]
#                  [--json FILE] [--faults N | --inject SPEC] [--no-crashes]
#                  [--crash-estimator-at T,..] [--crash-monitor-at T,..] [--crash-emulator-at T,..]
#                  [--rss-growth-limit-kib K] [--scenario S] [--seed N] [--rt-priority P]
#                  [--profile release|debug] [--no-build]
#                  [--rate-hz HZ] [--noise paper|none] [--slot NAME] [--emulator-outage-s S]
#                  [--warmup-s S]
#
# One logical estimator slot (`primary`; --slot) is served by a sequence of processes. Every S s the
# next algorithm of --estimators starts, seeds itself from the last estimate of the slot, warms up
# on the radar samples it buffered, announces readiness (ready file) and only then the old process
# is stopped (make before break). Crashes (SIGKILL) of the estimator, the monitor and the emulator
# happen at 37 %, 57 % and 77 % of the run unless given; the supervisor cleans the dead node's
# iceoryx2 resources and restarts the process. Defaults: 2 minutes, swap every 30 s, ekf,ycoo
# (ekf -> ycoo is a seeded swap the paper's YCOO needs; ycoo -> ekf changes algorithm; crash
# restarts use ekf, which can acquire from measurements), 12 random bad samples + one silence.
#
# Output in --out (default out/soak/<run-id>): soak.json, report-NNN.json (one monitor segment per
# monitor process), emulator-N.json, injected.json, one log per process instance.
# Exit code: 0 no unexplained loss and no RSS growth over the limit; 3 loss or growth; 1 failure;
# 2 bad arguments.
#
# Arguments (all checked before anything is created or started; a bad one exits 2). The soak
# supervisor checks --estimators (the algorithms the slot goes through in turn, repeats allowed;
# `soak --help` lists them), --scenario and --noise before it creates the out directory; this
# script checks the rest before the build (its log in a temporary file):
#   --minutes M          > 0 and <= 1440          --swap-every S  0 (no swaps)..86400 s
#   --run-id R           1-32 characters of [A-Za-z0-9_-]    --slot NAME  1-31 of [A-Za-z0-9_.-]
#   --stall-ms MS        50..1000: stalls (SIGSTOP, SIGCONT after 50..MS ms) of the emulator, the
#                        estimator and the monitor in turn; --stalls N of them (1..1000, default 3)
#   --faults N           integer 0..100000        --inject SPEC  KIND@T,.. or silence@T0-T1
#                        (KIND nan, inf, outlier, dup, reorder, backwards; T 0..86400 s)
#   --crash-*-at T,..    times 0..86400 s         --rss-growth-limit-kib K  integer 0..2^62
#   --seed N             integer 0..2^63-1        --rate-hz HZ  1..10000
#   --rt-priority P      1..99                    --emulator-outage-s, --warmup-s  0..3600 s
#   --json FILE          its directory must exist --out DIR  created (not an existing file)
SCRIPT=soak.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib/prelude.sh"
PROFILE=release
BUILD=1
RUN_ID="soak-$(date +%Y%m%d-%H%M%S)-$$"
OUT=""
PASS=()

while [[ $# -gt 0 ]]; do
  case "$1" in
    --no-build) BUILD=0; shift; continue ;;
    --no-crashes) PASS+=("$1"); shift; continue ;;
    -h|--help) usage_from_header; exit 0 ;;
    --profile|--run-id|--out|--minutes|--swap-every|--estimators|--slot|--scenario|--noise|--seed|\
    --rate-hz|--crash-estimator-at|--crash-monitor-at|--crash-emulator-at|--emulator-outage-s|\
    --faults|--inject|--warmup-s|--rss-growth-limit-kib|--json|--rt-priority|--stall-ms|--stalls)
      need_value "$@" ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
  case "$1" in
    --profile) check_choice "$1" "$2" 'release|debug'; PROFILE="$2" ;;
    --run-id) check_run_id "$1" "$2"; RUN_ID="$2" ;;
    --out) check_out_dir "$1" "$2"; OUT="$2" ;;
    --minutes) check_number "$1" "$2" '>0' 1440 ;;
    --swap-every) check_number "$1" "$2" 0 86400 ;;
    --slot) check_name "$1" "$2" ;;
    --seed) check_seed "$1" "$2" ;;
    --rate-hz) check_number "$1" "$2" 1 10000 ;;
    --crash-estimator-at|--crash-monitor-at|--crash-emulator-at) check_number_list "$1" "$2" 0 86400 ;;
    --emulator-outage-s|--warmup-s) check_number "$1" "$2" 0 3600 ;;
    --faults) check_int "$1" "$2" 0 100000 ;;
    --inject) check_inject "$1" "$2" ;;
    --rss-growth-limit-kib) check_int "$1" "$2" 0 4611686018427387904 ;;
    --json) check_output_file "$1" "$2" ;;
    --rt-priority) check_rt_priority "$1" "$2" ;;
    --stall-ms) check_int "$1" "$2" 50 1000 ;;
    --stalls) check_int "$1" "$2" 1 1000 ;;
  esac
  case "$1" in
    --profile|--run-id|--out) ;;
    *) PASS+=("$1" "$2") ;;
  esac
  shift 2
done
BIN="${CARGO_TARGET_DIR:-$ROOT/target}/$PROFILE"
BINARIES=(soak pipeline-tool estimator-run sensor-emulator monitor)
if [[ $BUILD == 1 ]]; then
  BUILD_LOG="$(mktemp "${TMPDIR:-/tmp}/soak-build.XXXXXX")"
  cargo_build_workspace "$PROFILE" "$BUILD_LOG"
  rm -f "$BUILD_LOG"
fi
need_binaries "$BIN" "${BINARIES[@]}"
OUT="${OUT:-$ROOT/out/soak/$RUN_ID}"
echo "soak.sh: run '$RUN_ID', output $OUT" >&2
# The supervisor stops every child and cleans the run's iceoryx2 resources itself; this trap
# covers a supervisor that is itself killed. Exit 2: it refused its arguments and started
# nothing (the out directory is its to create).
rc=0
cleanup() {
  if [[ $rc == 2 ]]; then
    echo "$SCRIPT: the soak supervisor refused the arguments (its message above)" >&2
  else
    "$BIN/pipeline-tool" clean --run-id "$RUN_ID" >/dev/null 2>&1 || true
  fi
}
trap cleanup EXIT
"$BIN/soak" --run-id "$RUN_ID" --out "$OUT" --bin-dir "$BIN" "${PASS[@]}" || rc=$?
exit $rc
