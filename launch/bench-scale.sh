#!/usr/bin/env bash
# launch/bench-scale.sh: the multi-target scale benchmark. For every rate and vehicle count N it
# runs the live pipeline once through the one launcher (pipeline-launch --scene scale-N
# --scene-rate-hz RATE: sensor-emulator streaming the scale scene, one tracker-run, the
# monitor) and collects per (N, rate): scans, latency scan publish -> track-list publish
# p50/p99/max, deadline misses (deadline = one scan period), the tracker's, emulator's and
# monitor's CPU %, the tracker's RSS, GOSPA; then the largest N without a deadline miss at each
# rate, which process saturates first, and the exponent of the tracker's CPU time per scan
# against N (least squares on log-log, N = 100..10000).
#
#   launch/bench-scale.sh [--json F] [--plot F.png] [--rates 10,100]
#                         [--vehicles 1,100,1000,2000,5000,10000,20000,50000] [--seconds S]
#                         [--out DIR] [--tracker-algo ALGO]
#                         [--rt-priority P | --no-rt | --rt-only] [--no-build]
#
# Scale scenes: traffic::builtin::scale_scene(N, RATE, 0): 2500 m^2 per vehicle, clutter 1e-5
# per m^2 per scan, sigma 0.5 m, P_D 0.95 (vehicles enter and leave: about half are in view).
# Default --seconds 10; rows above 10000 vehicles run a quarter of that, but never fewer than
# 50 scans (5 s at 10 Hz, 2.5 s at 100 Hz by default). The default: 8 sizes x 2 rates x 2
# scheduling modes = 32 runs of about 6-15 s each on the 2-core VM (under 10 minutes).
# Pinning is the launcher's default (emulator and monitor on CPU 0, the tracker on CPU 1).
# Every (N, rate) runs twice in one invocation: with the emulator, the tracker and the
# monitor's ingest at SCHED_FIFO --rt-priority P (default 50; needs root, CAP_SYS_NICE or an
# rtprio limit, else each process warns and runs at normal priority), so that other load on
# the machine does not delay them, and without (the "no-rt" rows, beside them); --no-rt runs
# only the rows without, --rt-only only the SCHED_FIFO rows.
# Output: DIR (default out/bench-scale/DATE) holds one run directory per (N, rate, mode) with
# the monitor's report.json, scans.csv, summary.txt and every log; the tables are printed (the
# SCHED_FIFO rows, then the no-rt rows), --json writes {"rows":[...],
# "max_vehicles_no_miss":{"10":N,"100":N},"saturates_first":..,"cost_exponent":..,
# "machine":..} of the SCHED_FIFO rows (of the no-rt rows with --no-rt) and adds
# "max_vehicles_no_miss_no_rt" and "rows_no_rt" of the no-rt rows; --plot the log-log figure
# of the SCHED_FIFO rows (monitor/examples/bench_scale.rs).
#
# --tracker-algo: the filter of each track (pipeline-launch --trackers, default traffic-imm);
# after the build (its log in a temporary file) `pipeline-launch --check-only` checks it in the
# first run's flags, before the output directory is created.
#
# Needs python3 for the JSON of both modes. Exit code: 0 when every run produced a report
# (deadline misses are results, not failures); 1 otherwise; 2 for bad arguments.
SCRIPT=bench-scale.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib/prelude.sh"
JSON=""
PLOT=""
RATES=10,100
VEHICLES=1,100,1000,2000,5000,10000,20000,50000
SECONDS_PER_RUN=10
OUT=""
ALGO=traffic-imm
BUILD=1
RT=(--rt-priority 50)
MODES=(rt no-rt)

while [[ $# -gt 0 ]]; do
  case "$1" in
    --no-build) BUILD=0; shift; continue ;;
    --no-rt) MODES=(no-rt); shift; continue ;;
    --rt-only) MODES=(rt); shift; continue ;;
    -h|--help) usage_from_header; exit 0 ;;
    --json|--plot|--rates|--vehicles|--seconds|--out|--tracker-algo|--rt-priority) need_value "$@" ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
  case "$1" in
    --json) check_output_file "$1" "$2"; JSON="$2" ;;
    --plot) check_output_file "$1" "$2"; PLOT="$2" ;;
    --rates) check_number_list "$1" "$2" 0.1 1000; RATES="$2" ;;
    --vehicles) _split_list "$1" "$2"; for v in "${_ITEMS[@]}"; do check_int "$1" "$v" 1 100000; done; VEHICLES="$2" ;;
    --seconds) check_number "$1" "$2" 1 3600; SECONDS_PER_RUN="$2" ;;
    --out) check_out_dir "$1" "$2"; OUT="$2" ;;
    --tracker-algo) ALGO="$2" ;;
    --rt-priority) check_rt_priority "$1" "$2"; RT=(--rt-priority "$2") ;;
  esac
  shift 2
done

TARGET_DIR="${CARGO_TARGET_DIR:-$ROOT/target}"
BIN="$TARGET_DIR/release"
if [[ $BUILD == 1 ]]; then
  BUILD_LOG="$(mktemp "${TMPDIR:-/tmp}/bench-scale-build.XXXXXX")"
  cargo_build_workspace release "$BUILD_LOG" --examples
  rm -f "$BUILD_LOG"
fi
need_binaries "$BIN" tracker-run sensor-emulator monitor pipeline-launch
need_binaries "$BIN/examples" bench_scale
[[ -z "$JSON" ]] || command -v python3 >/dev/null || die "python3 is needed for --json"
IFS=',' read -r -a RATE_LIST <<< "$RATES"
IFS=',' read -r -a N_LIST <<< "$VEHICLES"

# The launcher's scheduling flags of a mode.
sched_flags() { if [[ $1 == rt ]]; then echo "${RT[@]}"; fi; }
# Seconds of one run: --seconds; above 10000 vehicles a quarter of it, but at least 50 scans.
seconds_for() {
  awk -v s="$SECONDS_PER_RUN" -v n="$1" -v r="$2" \
    'BEGIN { t = s; if (n > 10000) { t = s / 4; if (t < 50 / r) t = 50 / r }; print t }'
}

# The tracker algorithm, in the first run's flags (the sizes and rates are checked above).
# shellcheck disable=SC2046
check_with "$BIN/pipeline-launch" --check-only --scene "scale-${N_LIST[0]}" --scene-rate-hz "${RATE_LIST[0]}" \
  --duration "$(seconds_for "${N_LIST[0]}" "${RATE_LIST[0]}")" --trackers "$ALGO" $(sched_flags "${MODES[0]}")
OUT="${OUT:-$ROOT/out/bench-scale/$(date +%Y%m%d-%H%M%S)}"
mkdir -p "$OUT"

LOAD_BEFORE="$(cut -d' ' -f1-3 /proc/loadavg)"
RUNS_RT=()
RUNS_NO_RT=()
FAILED=0
for rate in "${RATE_LIST[@]}"; do
  for n in "${N_LIST[@]}"; do
    secs="$(seconds_for "$n" "$rate")"
    for mode in "${MODES[@]}"; do
      dir="$OUT/n$n-r$rate-$mode"
      run_id="bscale-$n-${rate//./_}-$mode-$$"
      echo "$SCRIPT: N = $n at $rate Hz ($mode) for $secs s ($dir)" >&2
      # The monitor's exit 4 (a scan without its list) is a result here, so pipeline-launch's
      # exit code is not the verdict; the report is.
      # shellcheck disable=SC2046
      "$BIN/pipeline-launch" --run-id "${run_id:0:32}" --out "$dir" --bin-dir "$BIN" \
        --scene "scale-$n" --scene-rate-hz "$rate" --duration "$secs" \
        --trackers "$ALGO" --seed 1 $(sched_flags "$mode") > "$dir.stdout" 2> "$dir.log" || true
      if [[ -f "$dir/report.json" && -f "$dir/emulator.json" ]]; then
        if [[ $mode == rt ]]; then RUNS_RT+=("$n:$rate:$dir"); else RUNS_NO_RT+=("$n:$rate:$dir"); fi
      else
        echo "$SCRIPT: N = $n at $rate Hz ($mode) produced no report (see $dir.log)" >&2
        FAILED=1
      fi
    done
  done
done
LOAD_AFTER="$(cut -d' ' -f1-3 /proc/loadavg)"
LOAD_TEXT="load average before $LOAD_BEFORE, after $LOAD_AFTER; $(nproc) CPUs"
# The main report: the SCHED_FIFO rows (the no-rt rows when only they ran).
MAIN=(${RUNS_RT[@]+"${RUNS_RT[@]}"})
MAIN_MODE="SCHED_FIFO"
if [[ ${#MAIN[@]} -eq 0 ]]; then MAIN=(${RUNS_NO_RT[@]+"${RUNS_NO_RT[@]}"}); MAIN_MODE="no-rt"; fi
REPORT_ARGS=(--load "$LOAD_TEXT")
[[ -n "$JSON" ]] && REPORT_ARGS+=(--json "$JSON")
[[ -n "$PLOT" ]] && REPORT_ARGS+=(--plot "$PLOT")
echo "== $MAIN_MODE" | tee "$OUT/table.txt"
"$BIN/examples/bench_scale" "${REPORT_ARGS[@]}" ${MAIN[@]+"${MAIN[@]}"} | tee -a "$OUT/table.txt"
if [[ ${#RUNS_NO_RT[@]} -gt 0 ]]; then
  NO_RT_JSON="$OUT/no-rt.json"
  if [[ $MAIN_MODE != no-rt ]]; then
    echo "== no-rt (without SCHED_FIFO)" | tee -a "$OUT/table.txt"
    "$BIN/examples/bench_scale" --load "$LOAD_TEXT" --json "$NO_RT_JSON" "${RUNS_NO_RT[@]}" \
      | tee -a "$OUT/table.txt"
  elif [[ -n "$JSON" ]]; then
    cp "$JSON" "$NO_RT_JSON"
  fi
  if [[ -n "$JSON" && -f "$NO_RT_JSON" && -f "$JSON" ]]; then
    python3 - "$JSON" "$NO_RT_JSON" <<'PY'
import json, sys
main_path, no_rt_path = sys.argv[1], sys.argv[2]
with open(main_path) as f:
    main = json.load(f)
with open(no_rt_path) as f:
    no_rt = json.load(f)
main["max_vehicles_no_miss_no_rt"] = no_rt["max_vehicles_no_miss"]
main["rows_no_rt"] = no_rt["rows"]
with open(main_path + ".tmp", "w") as f:
    json.dump(main, f, indent=2)
    f.write("\n")
PY
    mv "$JSON.tmp" "$JSON"
  fi
fi
echo "$SCRIPT: machine load average before $LOAD_BEFORE, after $LOAD_AFTER; runs in $OUT" >&2
exit "$FAILED"
