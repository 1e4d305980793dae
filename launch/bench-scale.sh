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
#                         [--vehicles 1,10,100,1000,3000,10000] [--seconds S] [--out DIR]
#                         [--tracker-algo ALGO] [--rt-priority P | --no-rt] [--no-build]
#
# Scale scenes: traffic::builtin::scale_scene(N, RATE, 0): 2500 m^2 per vehicle, clutter 1e-5
# per m^2 per scan, sigma 0.5 m, P_D 0.95 (vehicles enter and leave: about half are in view).
# Default --seconds 10: 12 runs of about 12-15 s each on the 2-core VM (well under 10 minutes).
# Pinning is the launcher's default (emulator and monitor on CPU 0, the tracker on CPU 1);
# the emulator, the tracker and the monitor's ingest run at SCHED_FIFO --rt-priority P (default
# 50; needs root, CAP_SYS_NICE or an rtprio limit, else each process warns and runs at normal
# priority), so that other load on the machine does not delay them; --no-rt measures without.
# Output: DIR (default out/bench-scale/DATE) holds one run directory per (N, rate) with the
# monitor's report.json, scans.csv, summary.txt and every log; the table is printed, --json
# writes {"rows":[...],"max_vehicles_no_miss":{"10":N,"100":N},"saturates_first":..,
# "cost_exponent":..,"machine":..}, --plot the log-log figure (monitor/examples/bench_scale.rs).
#
# --tracker-algo: the filter of each track (pipeline-launch --trackers, default traffic-imm);
# after the build (its log in a temporary file) `pipeline-launch --check-only` checks it in the
# first run's flags, before the output directory is created.
#
# Exit code: 0 when every run produced a report (deadline misses are results, not failures);
# 1 otherwise; 2 for bad arguments.
SCRIPT=bench-scale.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib/prelude.sh"
JSON=""
PLOT=""
RATES=10,100
VEHICLES=1,10,100,1000,3000,10000
SECONDS_PER_RUN=10
OUT=""
ALGO=traffic-imm
BUILD=1
RT=(--rt-priority 50)

while [[ $# -gt 0 ]]; do
  case "$1" in
    --no-build) BUILD=0; shift; continue ;;
    --no-rt) RT=(); shift; continue ;;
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
IFS=',' read -r -a RATE_LIST <<< "$RATES"
IFS=',' read -r -a N_LIST <<< "$VEHICLES"
# The tracker algorithm, in the first run's flags (the sizes and rates are checked above).
check_with "$BIN/pipeline-launch" --check-only --scene "scale-${N_LIST[0]}" --scene-rate-hz "${RATE_LIST[0]}" \
  --duration "$SECONDS_PER_RUN" --trackers "$ALGO" "${RT[@]}"
OUT="${OUT:-$ROOT/out/bench-scale/$(date +%Y%m%d-%H%M%S)}"
mkdir -p "$OUT"

LOAD_BEFORE="$(cut -d' ' -f1-3 /proc/loadavg)"
RUNS=()
FAILED=0
for rate in "${RATE_LIST[@]}"; do
  for n in "${N_LIST[@]}"; do
    dir="$OUT/n$n-r$rate"
    run_id="bscale-$n-${rate//./_}-$$"
    echo "$SCRIPT: N = $n at $rate Hz for $SECONDS_PER_RUN s ($dir)" >&2
    # The monitor's exit 4 (a scan without its list) is a result here, so pipeline-launch's
    # exit code is not the verdict; the report is.
    "$BIN/pipeline-launch" --run-id "${run_id:0:32}" --out "$dir" --bin-dir "$BIN" \
      --scene "scale-$n" --scene-rate-hz "$rate" --duration "$SECONDS_PER_RUN" \
      --trackers "$ALGO" --seed 1 "${RT[@]}" > "$dir.stdout" 2> "$dir.log" || true
    if [[ -f "$dir/report.json" && -f "$dir/emulator.json" ]]; then
      RUNS+=("$n:$rate:$dir")
    else
      echo "$SCRIPT: N = $n at $rate Hz produced no report (see $dir.log)" >&2
      FAILED=1
    fi
  done
done
LOAD_AFTER="$(cut -d' ' -f1-3 /proc/loadavg)"
REPORT_ARGS=(--load "load average before $LOAD_BEFORE, after $LOAD_AFTER; $(nproc) CPUs")
[[ -n "$JSON" ]] && REPORT_ARGS+=(--json "$JSON")
[[ -n "$PLOT" ]] && REPORT_ARGS+=(--plot "$PLOT")
"$BIN/examples/bench_scale" "${REPORT_ARGS[@]}" "${RUNS[@]}" | tee "$OUT/table.txt"
echo "$SCRIPT: machine load average before $LOAD_BEFORE, after $LOAD_AFTER; runs in $OUT" >&2
exit "$FAILED"
