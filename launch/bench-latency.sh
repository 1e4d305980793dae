#!/usr/bin/env bash
# launch/bench-latency.sh: latency of the pipeline beside its two floors, in one run, same cores.
#
#   launch/bench-latency.sh [--samples N] [--rate-hz HZ] [--wait MODE|all]
#                           [--scenario S] [--estimators ycoo,luenberger] [--cpu-a N] [--cpu-b N]
#                           [--json FILE] [--histogram FILE] [--plot FILE.png] [--out DIR]
#                           [--rt-priority P] [--no-build]
#
# For each requested wait mode (--wait all: every mode `pipeline-tool wait-modes` prints, one
# after the other):
# 1. timer floor: N absolute sleeps at the radar rate on CPU A (cyclictest-style; pipeline-tool
#    bench-timer), wake-up lateness; a miss is a wake-up later than the radar period.
# 2. bare hop: pipeline-tool bench-hop, N radar-sized samples through the pipeline's own radar
#    service settings, publisher on CPU A paced like the emulator, subscriber in another process on
#    CPU B waiting the same way as the estimators (--wait); receive minus publish time.
# 3. full pipeline: launch/run.sh for N radar samples (emulator and monitor on CPU A, estimators
#    on CPU B). Per estimator, from the monitor's report: latency radar publish -> estimate
#    publish (latency_us, the estimator's own hop and work), radar publish -> monitor receipt
#    (receipt_latency_us, two hops plus the work), CPU % of a core, deadline misses. "pipeline"
#    (the JSON's pipeline_us, a receipt latency) is the estimator served first (lowest p50).
# Printed per mode: every estimator beside the bare hop and the timer floor of the same run, and
# the goals (1 kHz: p50 <= 10 us, p99 <= 100 us with --wait predictive, CPU <= 25 % of a core
# without RT priority, <= 10 % with it; deadline misses no more than the timer floor's).
# --json: the document of one mode, or for several modes one object per mode name.
# --histogram FILE: the monitor's cyclictest-style histogram (+ FILE's stem.NAME.hgrm); with
#   several modes FILE's stem gets .MODE (lat.txt -> lat.predictive.txt).
# --plot FILE.png: a log-scale percentile plot of every estimator's estimate-publish latency,
#   the bare hops and the timer floors of the run (pipeline-tool plot-latency on the .hgrm files).
#
# Arguments (all checked before anything is created or started; a bad one exits 2). This
# script checks its own: --samples N (integer 2..10000000, and (N - 1) / rate <= 86400 s),
# --rate-hz 1..10000, --cpu-a and --cpu-b (CPU indices 0..nproc-1), --rt-priority 1..99, the
# directories of --json, --histogram and --plot, --out (not an existing file). --scenario,
# --estimators and --wait (a wait mode of pipeline-launch --help, or all: every one of
# `pipeline-tool wait-modes`) are pipeline-launch's: after the build (log in a temporary file)
# `pipeline-launch --check-only` checks them with the rest of the run's flags.
# Needs python3 (the report) besides bash, awk and coreutils.
SCRIPT=bench-latency.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib/prelude.sh"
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
HISTOGRAM=""
PLOT=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --no-build) BUILD=0; shift; continue ;;
    -h|--help) usage_from_header; exit 0 ;;
    --samples|--rate-hz|--wait|--scenario|--estimators|--cpu-a|--cpu-b|--json|--out|--rt-priority|\
    --histogram|--plot)
      need_value "$@" ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
  case "$1" in
    --samples) check_int "$1" "$2" 2 10000000; SAMPLES="$2" ;;
    --rate-hz) check_number "$1" "$2" 1 10000; RATE_HZ="$2" ;;
    --wait) WAIT="$2" ;;
    --histogram) check_output_file "$1" "$2"; HISTOGRAM="$2" ;;
    --plot) check_output_file "$1" "$2"; PLOT="$2" ;;
    --scenario) SCENARIO="$2" ;;
    --estimators) ESTIMATORS="$2" ;;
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
BINARIES=(pipeline-tool pipeline-launch estimator-run sensor-emulator monitor)
if [[ $BUILD == 1 ]]; then
  BUILD_LOG="$(mktemp "${TMPDIR:-/tmp}/bench-latency-build.XXXXXX")"
  cargo_build_workspace release "$BUILD_LOG"
  rm -f "$BUILD_LOG"
fi
need_binaries "$BIN" "${BINARIES[@]}"
RT=(); [[ -n "$RT_PRIO" ]] && RT=(--rt-priority "$RT_PRIO")
if [[ $WAIT == all ]]; then mapfile -t MODES < <("$BIN/pipeline-tool" wait-modes); else MODES=("$WAIT"); fi
# The pipeline run of every mode, checked by the launcher before anything is created.
for MODE in "${MODES[@]}"; do
  check_with "$BIN/pipeline-launch" --check-only --scenario "$SCENARIO" --estimators "$ESTIMATORS" \
    --duration "$DURATION" --rate-hz "$RATE_HZ" --wait "$MODE" --cpu-emulator "$CPU_A" \
    --cpu-monitor "$CPU_A" --cpu-estimators "$CPU_B" "${RT[@]}"
done
OUT="${OUT:-$ROOT/out/bench/$(date +%Y%m%d-%H%M%S)}"
mkdir -p "$OUT"
hist_of() { # the histogram file of mode $1
  local mode="$1" base
  if [[ -z "$HISTOGRAM" ]]; then echo "$OUT/$mode/histogram.txt"; return; fi
  if [[ ${#MODES[@]} == 1 ]]; then echo "$HISTOGRAM"; return; fi
  base="${HISTOGRAM%.*}"; [[ "$base" != "$HISTOGRAM" ]] || { echo "$HISTOGRAM.$mode"; return; }
  echo "$base.$mode.${HISTOGRAM##*.}"
}
LOAD_BEFORE=$(cut -d' ' -f1-3 /proc/loadavg)
RC=0
for MODE in "${MODES[@]}"; do
  D="$OUT/$MODE"; mkdir -p "$D"
  echo "bench [$MODE]: timer floor ($SAMPLES wake-ups at $RATE_HZ Hz on cpu $CPU_A)" >&2
  "$BIN/pipeline-tool" bench-timer --samples "$SAMPLES" --rate-hz "$RATE_HZ" --cpu "$CPU_A" "${RT[@]}" \
    --hgrm "$D/timer.hgrm" >"$D/timer.json"
  echo "bench [$MODE]: bare hop ($SAMPLES samples, --wait $MODE, cpu $CPU_A -> cpu $CPU_B)" >&2
  "$BIN/pipeline-tool" bench-hop --samples "$SAMPLES" --rate-hz "$RATE_HZ" --wait "$MODE" \
    --cpu-pub "$CPU_A" --cpu-sub "$CPU_B" "${RT[@]}" --hgrm "$D/hop.hgrm" >"$D/hop.json"
  echo "bench [$MODE]: full pipeline ($ESTIMATORS, $DURATION s of $SCENARIO)" >&2
  PIPE_RC=0
  "$ROOT/launch/run.sh" --no-build --scenario "$SCENARIO" --estimators "$ESTIMATORS" --duration "$DURATION" \
    --rate-hz "$RATE_HZ" --wait "$MODE" --cpu-emulator "$CPU_A" --cpu-monitor "$CPU_A" --cpu-estimators "$CPU_B" \
    "${RT[@]}" --histogram "$(hist_of "$MODE")" --out "$D/pipeline" >"$D/pipeline.txt" 2>"$D/pipeline.log" || PIPE_RC=$?
  echo "$PIPE_RC" >"$D/pipeline.rc"
  [[ $PIPE_RC == 0 ]] || RC=$PIPE_RC
done
LOAD_AFTER=$(cut -d' ' -f1-3 /proc/loadavg)

MODES_CSV=$(IFS=,; echo "${MODES[*]}")
HISTS=(); for MODE in "${MODES[@]}"; do HISTS+=("$(hist_of "$MODE")"); done
HISTS_CSV=$(IFS=,; echo "${HISTS[*]}")
python3 - "$OUT" "$JSON" "$MODES_CSV" "$HISTS_CSV" "$RATE_HZ" "$RT_PRIO" "$LOAD_BEFORE" "$LOAD_AFTER" "$PLOT" <<'PY'
import json, os, re, sys
out, json_path, modes, hists, rate_hz, rt_prio, load_before, load_after, plot = sys.argv[1:10]
modes, hists, rate_hz = modes.split(","), hists.split(","), float(rate_hz)
KEYS = ("p50", "p99", "p999", "max")
def pick(d):
    return {k: d[k] for k in KEYS}
def row(name, d):
    return f"{name:<36}" + "".join(f"{d[k]:>10.1f}" if d.get(k) is not None else f"{'-':>10}" for k in KEYS)
def p50(d):
    return d["p50"] if d.get("p50") is not None else float("inf")
def hgrm_path(hist, name):
    stem, _ = os.path.splitext(os.path.basename(hist))
    safe = re.sub(r"[^A-Za-z0-9._-]", "_", name)
    return os.path.join(os.path.dirname(hist) or ".", f"{stem}.{safe}.hgrm")
docs, series = {}, []
cpu_goal = 10.0 if rt_prio else (25.0 if rate_hz > 100 else 3.0)
for mode, hist in zip(modes, hists):
    d = f"{out}/{mode}"
    timer = json.load(open(f"{d}/timer.json"))
    hop = json.load(open(f"{d}/hop.json"))
    pipe_rc = int(open(f"{d}/pipeline.rc").read())
    try:
        rep = json.load(open(f"{d}/pipeline/report.json"))
    except (OSError, ValueError) as e:
        print(f"[{mode}] no report ({e}); run.sh exited with {pipe_rc}, see {d}/pipeline.log")
        docs[mode] = {"wait": mode, "error": f"no report, run.sh exit {pipe_rc}"}
        continue
    ests = rep["estimators"]
    best = min(ests, key=lambda n: p50(ests[n]["receipt_latency_us"]))
    worst = max(ests, key=lambda n: p50(ests[n]["receipt_latency_us"]))
    pipe = ests[best]["receipt_latency_us"]
    misses = sum(e["deadline_misses"] for e in ests.values())
    two_hop = {k: 2 * hop[k] for k in KEYS}
    print(f"== --wait {mode}: latency in us, {rep['deadline_us']:.0f} us deadline")
    print(f"{'':<36}{'p50':>10}{'p99':>10}{'p99.9':>10}{'max':>10}")
    for n in sorted(ests):
        print(row(f"{n}: radar -> estimate publish", ests[n]["latency_us"]))
        print(row(f"{n}: radar -> monitor receipt", ests[n]["receipt_latency_us"]))
    print(row("bare hop", hop))
    print(row("timer floor (wake-up lateness)", timer))
    overhead = p50(pipe) / two_hop["p50"] - 1
    print(f"receipt over two bare hops at p50 (via {best}): {100 * overhead:+.1f} %")
    for n, e in sorted(ests.items()):
        l = e["latency_us"]
        goals = []
        if mode == "predictive" and l.get("p50") is not None:
            goals.append(f"p50 {'ok' if l['p50'] <= 10 else 'MISSED'} (<= 10 us)")
            goals.append(f"p99 {'ok' if l['p99'] <= 100 else 'MISSED'} (<= 100 us)")
        if mode != "spin":
            goals.append(f"cpu {'ok' if e['cpu_percent'] <= cpu_goal else 'MISSED'} (<= {cpu_goal:g} %)")
        floor = timer['deadline_misses']
        goals.append(f"misses ok (<= the floor's {floor})" if e['deadline_misses'] <= floor
                     else f"misses MORE than the floor's {floor}")
        print(f"  {n}: cpu {e['cpu_percent']:.2f} % of a core, deadline misses {e['deadline_misses']}, "
              f"compute p50 {e['compute_ns']['p50']} ns p99 {e['compute_ns']['p99']} ns, complete {e['missing'] == 0}; " + ", ".join(goals))
    print("  processes: " + ", ".join(f"{n} {p['cpu_percent']:.2f} %" for n, p in sorted(rep["processes"].items())))
    print("  cores: " + ", ".join(f"cpu{c} {v['busy_percent']:.1f} % busy" for c, v in sorted(rep["cores"].items())))
    if pipe_rc != 0:
        print(f"  WARNING: run.sh exited with {pipe_rc} (see {d}/pipeline.log)")
    docs[mode] = {
        "bare_hop_us": pick(hop),
        "timer_floor_us": pick(timer),
        "pipeline_us": pick(pipe),
        "pipeline_estimator": best,
        "pipeline_worst_us": pick(ests[worst]["receipt_latency_us"]),
        "overhead_p50_ratio": overhead,
        "pipeline_over_two_hops_p50": p50(pipe) / two_hop["p50"],
        "deadline_misses": {"pipeline": misses, "timer_floor": timer["deadline_misses"]},
        "wait": mode,
        "rate_hz": rate_hz,
        "rt_priority": int(rt_prio) if rt_prio else None,
        "load_average": {"before": load_before, "after": load_after},
        "run_exit_code": pipe_rc,
        "estimators": {n: {"cpu_percent": e["cpu_percent"], "compute_ns": e["compute_ns"],
                           "latency_us": e["latency_us"], "receipt_latency_us": e["receipt_latency_us"],
                           "deadline_misses": e["deadline_misses"], "missing": e["missing"]}
                       for n, e in ests.items()},
    }
    for n in sorted(ests):
        series.append(f"{n} ({mode})={hgrm_path(hist, n)}")
    series.append(f"bare hop ({mode})={d}/hop.hgrm")
    series.append(f"timer floor ({mode} run)={d}/timer.hgrm")
print(f"load average before {load_before}, after {load_after}")
if json_path:
    doc = docs[modes[0]] if len(modes) == 1 else docs
    with open(json_path + ".tmp", "w") as f:
        json.dump(doc, f, indent=2)
    os.replace(json_path + ".tmp", json_path)
with open(f"{out}/plot-series.txt", "w") as f:
    f.write("\n".join(series) + "\n")
PY
if [[ -n "$PLOT" ]]; then
  mapfile -t SERIES <"$OUT/plot-series.txt"
  TITLE="latency at $RATE_HZ Hz, radar publish -> estimate publish (${RT_PRIO:+SCHED_FIFO $RT_PRIO}${RT_PRIO:-no RT priority})"
  "$BIN/pipeline-tool" plot-latency --out "$PLOT" --title "$TITLE" "${SERIES[@]}" || RC=1
fi
exit $RC
