#!/usr/bin/env bash
# launch/bench-scale.sh: the multi-target scale benchmark. For every rate, vehicle count N and
# priority (SCHED_FIFO and without) it runs the live pipeline once through the one launcher
# (pipeline-launch --scene scale-N --scene-rate-hz RATE: sensor-emulator streaming the scale
# scene, one tracker-run, the monitor) and collects per run: scans, latency scan publish ->
# track-list publish p50/p99/max, deadline misses (deadline = one scan period), the tracker's,
# emulator's and monitor's CPU %, the tracker's RSS, GOSPA; then, per rate and priority, the
# largest N without a deadline miss, which process saturates first, and the exponent of the
# tracker's CPU time per scan against N (least squares on log-log, N = 100..10000).
#
#   launch/bench-scale.sh [--json F] [--plot F.png] [--rates 10,100]
#                         [--vehicles 1,10,100,1000,2000,3000,5000,10000,20000,50000]
#                         [--seconds S] [--out DIR] [--tracker-algo ALGO] [--association A]
#                         [--rt-priority P] [--modes rt,no-rt | --no-rt] [--shards K]
#                         [--no-pin] [--no-build]
#
# Scale scenes: traffic::builtin::scale_scene(N, RATE, 0): 2500 m^2 per vehicle, clutter 1e-5
# per m^2 per scan, sigma 0.5 m, P_D 0.95 (vehicles enter and leave: about half are in view).
# Default --seconds 6 per run; rows above 10 000 vehicles run max(S / 2, 50 scans): 40 runs of
# about 8-12 s each on the 2-core VM (under 10 minutes).
# Pinning is the launcher's default (emulator and monitor on CPU 0, the tracker on CPU 1);
# with the `rt` mode the emulator, the tracker and the monitor's ingest run at SCHED_FIFO
# --rt-priority P (default 50; needs root, CAP_SYS_NICE or an rtprio limit, else each process
# warns and runs at normal priority), so that other load on the machine does not delay them;
# `no-rt` runs the same row without. --modes picks them (default both, each row RT first);
# --no-rt is --modes no-rt.
# Output: DIR (default out/bench-scale/DATE) holds one run directory per (N, rate, mode) with
# the monitor's report.json, scans.csv, summary.txt and every log; the table is printed, --json
# writes {"rows":[...],"max_vehicles_no_miss":{"10":N,"100":N},
# "max_vehicles_no_miss_no_rt":{..},"saturates_first":..,"cost_exponent":..,"machine":..} (the
# fields without a suffix for the RT rows), --plot the log-log figure
# (monitor/examples/bench_scale.rs).
#
# --tracker-algo: the filter of each track (pipeline-launch --trackers, default traffic-imm);
# after the build (its log in a temporary file) `pipeline-launch --check-only` checks it in the
# first run's flags, before the output directory is created. --association: the tracker's
# (pipeline-launch --tracker-association; default jpda, the association that keeps up at these
# scales: the tracker's own default, pmbm, costs 2-16 times more per scan, see
# docs/multi-target-pipeline.md; `--association pmbm` measures it).
#
# --shards K (1..16, default 1): the tracker as K tracker-run shards (pipeline-launch
# --tracker-shards K: vertical stripes of the scene's x range, their hand-over, the monitor
# judging their union), all pinned to the trackers' CPU; the rows are the union's, the tracker's
# CPU % and RSS the shards' sum, each shard's CPU % printed under its row and in the JSON
# (`shards`, `shard_cpu_percent`). --hosts is not offered.
# --no-pin: pin no process (pipeline-launch --no-pin), so that the kernel may spread the shards
# over the cores.
#
# Exit code: 0 when every run produced a report (deadline misses are results, not failures);
# 1 otherwise; 2 for bad arguments.
SCRIPT=bench-scale.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib/prelude.sh"
JSON=""
PLOT=""
RATES=10,100
VEHICLES=1,10,100,1000,2000,3000,5000,10000,20000,50000
SECONDS_PER_RUN=6
OUT=""
ALGO=traffic-imm
ASSOCIATION=jpda
BUILD=1
RT_PRIORITY=50
MODES=rt,no-rt
SHARDS=1
PIN_FLAGS=()

while [[ $# -gt 0 ]]; do
  case "$1" in
    --no-build) BUILD=0; shift; continue ;;
    --no-rt) MODES=no-rt; shift; continue ;;
    --no-pin) PIN_FLAGS=(--no-pin); shift; continue ;;
    -h|--help) usage_from_header; exit 0 ;;
    --json|--plot|--rates|--vehicles|--seconds|--out|--tracker-algo|--association|--rt-priority|--modes|--shards) need_value "$@" ;;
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
    --association) ASSOCIATION="$2" ;;
    --shards) check_int "$1" "$2" 1 16; SHARDS="$2" ;;
    --rt-priority) check_rt_priority "$1" "$2"; RT_PRIORITY="$2" ;;
    --modes) _split_list "$1" "$2"
             for m in "${_ITEMS[@]}"; do
               [[ $m == rt || $m == no-rt ]] || die "--modes: '$m' is not rt or no-rt"
             done
             MODES="$2" ;;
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
IFS=',' read -r -a MODE_LIST <<< "$MODES"
# The pipeline-launch flags of a mode, into MODE_FLAGS.
mode_flags() {
  MODE_FLAGS=()
  if [[ $1 == rt ]]; then MODE_FLAGS=(--rt-priority "$RT_PRIORITY"); fi
}
# A run's length: S, or for more than 10 000 vehicles max(S / 2, 50 scans).
run_seconds() {
  awk -v s="$SECONDS_PER_RUN" -v n="$1" -v r="$2" \
    'BEGIN { d = s; if (n > 10000) { d = s / 2; if (d * r < 50) d = 50 / r }; print d }'
}
# The tracker algorithm, in the first run's flags (the sizes and rates are checked above).
mode_flags "${MODE_LIST[0]}"
check_with "$BIN/pipeline-launch" --check-only --scene "scale-${N_LIST[0]}" --scene-rate-hz "${RATE_LIST[0]}" \
  --duration "$SECONDS_PER_RUN" --trackers "$ALGO" --tracker-association "$ASSOCIATION" \
  --tracker-shards "$SHARDS" "${PIN_FLAGS[@]}" "${MODE_FLAGS[@]}"
OUT="${OUT:-$ROOT/out/bench-scale/$(date +%Y%m%d-%H%M%S)}"
mkdir -p "$OUT"

LOAD_BEFORE="$(cut -d' ' -f1-3 /proc/loadavg)"
RUNS=()
FAILED=0
for rate in "${RATE_LIST[@]}"; do
  for n in "${N_LIST[@]}"; do
    for mode in "${MODE_LIST[@]}"; do
      dir="$OUT/n$n-r$rate-$mode"
      run_id="bscale-$n-${rate//./_}-$mode-k$SHARDS-$$"
      secs="$(run_seconds "$n" "$rate")"
      echo "$SCRIPT: N = $n at $rate Hz, $mode, for $secs s ($dir)" >&2
      # The monitor's exit 4 (a scan without its list) is a result here, so pipeline-launch's
      # exit code is not the verdict; the report is.
      mode_flags "$mode"
      "$BIN/pipeline-launch" --run-id "${run_id:0:32}" --out "$dir" --bin-dir "$BIN" \
        --scene "scale-$n" --scene-rate-hz "$rate" --duration "$secs" \
        --trackers "$ALGO" --tracker-association "$ASSOCIATION" --tracker-shards "$SHARDS" \
        "${PIN_FLAGS[@]}" --seed 1 "${MODE_FLAGS[@]}" > "$dir.stdout" 2> "$dir.log" || true
      if [[ -f "$dir/report.json" && -f "$dir/emulator.json" ]]; then
        RUNS+=("$n:$rate:$mode:$dir")
      else
        echo "$SCRIPT: N = $n at $rate Hz ($mode) produced no report (see $dir.log)" >&2
        FAILED=1
      fi
    done
  done
done
LOAD_AFTER="$(cut -d' ' -f1-3 /proc/loadavg)"
REPORT_ARGS=(--load "load average before $LOAD_BEFORE, after $LOAD_AFTER; $(nproc) CPUs")
[[ -n "$JSON" ]] && REPORT_ARGS+=(--json "$JSON")
[[ -n "$PLOT" ]] && REPORT_ARGS+=(--plot "$PLOT")
"$BIN/examples/bench_scale" "${REPORT_ARGS[@]}" "${RUNS[@]}" | tee "$OUT/table.txt"
echo "$SCRIPT: machine load average before $LOAD_BEFORE, after $LOAD_AFTER; runs in $OUT" >&2
exit "$FAILED"
