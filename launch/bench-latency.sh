#!/usr/bin/env bash
# launch/bench-latency.sh: latency of the pipeline beside its two floors, in one run, same cores.
#
#   launch/bench-latency.sh [--samples N] [--rate-hz HZ] [--wait waitset|spin] [--scenario S]
#                           [--estimators ycoo,luenberger] [--cpu-a N] [--cpu-b N] [--json FILE]
#                           [--out DIR] [--rt-priority P] [--no-build]
#
# 1. timer floor: N absolute sleeps at the radar rate on CPU A (cyclictest-style; pipeline-tool
#    bench-timer), wake-up lateness; a miss is a wake-up later than the radar period.
# 2. bare hop: pipeline-tool bench-hop, N radar-sized samples through the pipeline's own radar
#    service settings, publisher on CPU A paced like the emulator, subscriber in another process on
#    CPU B waiting the same way as the estimators (--wait); receive minus publish time.
# 3. full pipeline: launch/run.sh for N radar samples (emulator and monitor on CPU A, estimators
#    on CPU B). Its end-to-end latency is radar publish -> monitor receipt of the estimate (two
#    hops plus the estimator's work). Every estimator is printed; "pipeline" (and the JSON's
#    pipeline_us) is the one served first (lowest p50): estimators sharing CPU B are woken one
#    after the other, so the others also queue behind it (pipeline_worst_us).
# Printed: the pipeline's p50/p99/p99.9 beside twice the bare hop and beside the timer floor,
# with ratios; overhead_p50_ratio = pipeline p50 / (2 x bare-hop p50) - 1 (goal <= 0.20).
#
# Arguments (all checked before anything is created, built or started; a bad one exits 2):
#   --samples N      integer 2..10000000, and (N - 1) / rate <= 86400 s
#   --rate-hz HZ     1..10000                    --wait  waitset|spin
#   --scenario S     a built-in name or FILE or FILE#NAME
#   --estimators     as launch/run.sh: 1-16 of ALGO or NAME=ALGO (ycoo, ycoo-robust, luenberger,
#                    ekf, imm), names 1-31 bytes of [A-Za-z0-9_.-], unique
#   --cpu-a, --cpu-b CPU indices 0..(nproc - 1)   --rt-priority P  1..99
#   --json FILE      its directory must exist    --out DIR  created (not an existing file)
# Needs python3 (the report) besides bash, awk and coreutils.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
SCRIPT=bench-latency.sh
source "$ROOT/launch/lib/args.sh"
source "$ROOT/launch/lib/build.sh"
SAMPLES=10000
RATE_HZ=1000
WAIT=waitset
SCENARIO=lane_change
ESTIMATORS=ycoo,luenberger
CPU_A=0
CPU_B=$(cpu_default 1)
JSON=""
OUT=""
BUILD=1
RT_PRIO=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --no-build) BUILD=0; shift; continue ;;
    -h|--help) usage_from_header; exit 0 ;;
    --samples|--rate-hz|--wait|--scenario|--estimators|--cpu-a|--cpu-b|--json|--out|--rt-priority)
      need_value "$@" ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
  case "$1" in
    --samples) check_int "$1" "$2" 2 10000000; SAMPLES="$2" ;;
    --rate-hz) check_number "$1" "$2" 1 10000; RATE_HZ="$2" ;;
    --wait) check_choice "$1" "$2" 'waitset|spin'; WAIT="$2" ;;
    --scenario) check_scenario "$1" "$2"; SCENARIO="$2" ;;
    --estimators) check_estimators "$1" "$2"; ESTIMATORS="$2" ;;
    --cpu-a) check_cpu "$1" "$2"; CPU_A="$2" ;;
    --cpu-b) check_cpu "$1" "$2"; CPU_B="$2" ;;
    --json) check_output_file "$1" "$2"; JSON="$2" ;;
    --out) check_out_dir "$1" "$2"; OUT="$2" ;;
    --rt-priority) check_rt_priority "$1" "$2"; RT_PRIO="$2" ;;
  esac
  shift 2
done
# The pipeline run lasts (N - 1) / rate seconds: launch/run.sh's --duration rule.
DURATION=$(awk -v n="$SAMPLES" -v r="$RATE_HZ" 'BEGIN { printf "%.9g", (n - 1) / r }')
check_number "--samples $SAMPLES at --rate-hz $RATE_HZ: the pipeline duration" "$DURATION" '>0' 86400
command -v python3 >/dev/null || { echo "$SCRIPT: python3 is needed for the report" >&2; exit 1; }
BIN="${CARGO_TARGET_DIR:-$ROOT/target}/release"
BINARIES=(pipeline-tool estimator-run sensor-emulator monitor)
[[ $BUILD == 1 ]] || need_binaries "$BIN" "${BINARIES[@]}"
OUT="${OUT:-$ROOT/out/bench/$(date +%Y%m%d-%H%M%S)}"
mkdir -p "$OUT"
if [[ $BUILD == 1 ]]; then
  cargo_build release "$OUT/build.log" -p estimator-run -p sensor-emulator -p monitor -p pipeline-ops
  need_binaries "$BIN" "${BINARIES[@]}"
fi

RT=(); [[ -n "$RT_PRIO" ]] && RT=(--rt-priority "$RT_PRIO")
echo "bench: timer floor ($SAMPLES wake-ups at $RATE_HZ Hz on cpu $CPU_A)" >&2
"$BIN/pipeline-tool" bench-timer --samples "$SAMPLES" --rate-hz "$RATE_HZ" --cpu "$CPU_A" "${RT[@]}" >"$OUT/timer.json"
echo "bench: bare hop ($SAMPLES samples, --wait $WAIT, cpu $CPU_A -> cpu $CPU_B)" >&2
"$BIN/pipeline-tool" bench-hop --samples "$SAMPLES" --rate-hz "$RATE_HZ" --wait "$WAIT" \
  --cpu-pub "$CPU_A" --cpu-sub "$CPU_B" "${RT[@]}" >"$OUT/hop.json"
echo "bench: full pipeline ($ESTIMATORS, $DURATION s of $SCENARIO)" >&2
PIPE_RC=0
"$ROOT/launch/run.sh" --no-build --scenario "$SCENARIO" --estimators "$ESTIMATORS" --duration "$DURATION" \
  --rate-hz "$RATE_HZ" --wait "$WAIT" --cpu-emulator "$CPU_A" --cpu-monitor "$CPU_A" --cpu-estimators "$CPU_B" \
  "${RT[@]}" --out "$OUT/pipeline" >"$OUT/pipeline.txt" 2>"$OUT/pipeline.log" || PIPE_RC=$?

python3 - "$OUT" "$JSON" "$WAIT" "$PIPE_RC" <<'PY'
import json, sys
out, json_path, wait, pipe_rc = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
timer = json.load(open(f"{out}/timer.json"))
hop = json.load(open(f"{out}/hop.json"))
rep = json.load(open(f"{out}/pipeline/report.json"))
ests = rep["estimators"]
best = min(ests, key=lambda n: ests[n]["receipt_latency_us"]["p50"])
worst = max(ests, key=lambda n: ests[n]["receipt_latency_us"]["p50"])
pipe = ests[best]["receipt_latency_us"]
misses = sum(e["deadline_misses"] for e in ests.values())
def row(name, d, keys=("p50", "p99", "p999", "max")):
    return f"{name:<34}" + "".join(f"{d[k]:>10.1f}" for k in keys)
two_hop = {k: 2 * hop[k] for k in ("p50", "p99", "p999", "max")}
print(f"latency in us ({wait}); pipeline = radar publish -> monitor receipt of the estimate")
print(f"{'':<34}{'p50':>10}{'p99':>10}{'p99.9':>10}{'max':>10}")
for n in sorted(ests, key=lambda n: ests[n]["receipt_latency_us"]["p50"]):
    print(row(f"pipeline via {n}", ests[n]["receipt_latency_us"]))
print(row("2 x bare hop", two_hop))
print(row("bare hop", hop))
print(row("timer floor (wake-up lateness)", timer))
print(f"{'pipeline / (2 x bare hop)':<34}" + "".join(f"{pipe[k] / two_hop[k]:>10.2f}" for k in ("p50", "p99", "p999", "max")))
print(f"{'pipeline / timer floor':<34}" + "".join(f"{pipe[k] / max(timer[k], 1e-9):>10.2f}" for k in ("p50", "p99", "p999", "max")))
overhead = pipe["p50"] / two_hop["p50"] - 1
print(f"overhead over two bare hops at p50 (via {best}): {100 * overhead:.1f} % (goal <= 20 %)")
print(f"deadline misses ({rep['deadline_us']:.0f} us, radar publish -> estimate publish): pipeline {misses}, timer floor {timer['deadline_misses']}")
for n, e in sorted(ests.items()):
    print(f"{n}: cpu {e['cpu_percent']:.2f} % of a core (goal < 5 %), compute per radar sample p50 {e['compute_ns']['p50']} ns p99 {e['compute_ns']['p99']} ns max {e['compute_ns']['max']} ns, "
          f"estimate publish p50 {e['latency_us']['p50']:.1f} us p99 {e['latency_us']['p99']:.1f} us, complete {e['missing'] == 0}")
print(f"processes: " + ", ".join(f"{n} {p['cpu_percent']:.2f} %" for n, p in sorted(rep["processes"].items())))
print(f"cores: " + ", ".join(f"cpu{c} {v['busy_percent']:.1f} % busy" for c, v in sorted(rep["cores"].items())))
if pipe_rc != 0:
    print(f"WARNING: run.sh exited with {pipe_rc} (see {out}/pipeline.log)")
if json_path:
    doc = {
        "bare_hop_us": {k: hop[k] for k in ("p50", "p99", "p999", "max")},
        "timer_floor_us": {k: timer[k] for k in ("p50", "p99", "p999", "max")},
        "pipeline_us": {k: pipe[k] for k in ("p50", "p99", "p999", "max")},
        "pipeline_estimator": best,
        "pipeline_worst_us": {k: ests[worst]["receipt_latency_us"][k] for k in ("p50", "p99", "p999", "max")},
        "overhead_p50_ratio": overhead,
        "pipeline_over_two_hops_p50": pipe["p50"] / two_hop["p50"],
        "deadline_misses": {"pipeline": misses, "timer_floor": timer["deadline_misses"]},
        "wait": wait,
        "estimators": {n: {"cpu_percent": e["cpu_percent"], "compute_ns": e["compute_ns"],
                           "latency_us": e["latency_us"], "receipt_latency_us": e["receipt_latency_us"]}
                       for n, e in ests.items()},
    }
    with open(json_path + ".tmp", "w") as f:
        json.dump(doc, f, indent=2)
    import os
    os.replace(json_path + ".tmp", json_path)
PY
exit $PIPE_RC
