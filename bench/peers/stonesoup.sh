#!/usr/bin/env bash
# bench/peers/stonesoup.sh: the Stone Soup yardstick for the multi-target tracker, end to end.
#
# 1. a venv under target/peers-venv (PEERS_VENV) with stonesoup==1.9.1 (and numpy, scipy) from
#    PyPI;
# 2. `estimator traffic export` of each scene (seed PEER_SEED, default 1): detections and truth;
# 3. ours: `estimator track --algo ekf|imm|ycoo-robust` with the scene's radar parameters, then
#    `estimator track-eval --json`;
# 4. Stone Soup: bench/peers/stonesoup_gnn.py (GNN, CV Kalman, Mahalanobis DistanceHypothesiser,
#    MultiMeasurementInitiator, UpdateTimeStepsDeleter) over the grid q {0.5, 2, 8} x gate
#    {chi2 99 %, 99.9 %} x min_points {2, 3} x deleter {3, 5} misses, in PEER_JOBS parallel
#    shards (default 2); each configuration scored with `estimator track-eval`, the best (lowest
#    mean GOSPA) reported;
# 5. cross-check: Stone Soup's own GOSPAMetric on the best Stone Soup tracks and on ours, beside
#    track-eval's number (they must agree to ~1e-6 relative);
# everything lands in target/peers/stonesoup/ (summary.json, table.txt, the CSVs).
#
#   bench/peers/stonesoup.sh [--scenes crossing,highway] [--json F] [--grid default|single]
#
# Arguments (checked before anything is created, installed or built; a bad one exits 2):
#   --scenes   comma-separated built-in scene names (crossing, highway)
#   --json     also copy the summary JSON to F
#   --grid     the Stone Soup tuning grid (default, 24 configurations) or one (single)
# Environment: PEER_JOBS (parallel Stone Soup shards, default 2), PEER_SEED (scan seed, default
# 1), PEER_REUSE=1 (keep the Stone Soup tracks of a previous run with the same grid and only
# rerun ours and the scoring).
# Needs python3 with venv and pip reaching PyPI, and cargo.
SCRIPT=bench/peers/stonesoup.sh
source "$(dirname "${BASH_SOURCE[0]}")/../../launch/lib/prelude.sh"
VENV=${PEERS_VENV:-target/peers-venv}
SCENES=crossing,highway
JSON_OUT=""
GRID=default
JOBS=${PEER_JOBS:-2}
SEED=${PEER_SEED:-1}
REUSE=${PEER_REUSE:-0}
while [[ $# -gt 0 ]]; do
  case "$1" in
    -h|--help) usage_from_header; exit 0 ;;
    --scenes) need_value "$@"; SCENES="$2"; shift 2 ;;
    --json) need_value "$@"; JSON_OUT="$2"; shift 2 ;;
    --grid) need_value "$@"; GRID="$2"; shift 2 ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
done
IFS=, read -r -a SCENE_LIST <<< "$SCENES"
[[ ${#SCENE_LIST[@]} -gt 0 ]] || die "--scenes is empty"
for s in "${SCENE_LIST[@]}"; do check_choice --scenes "$s" 'crossing|highway'; done
check_choice --grid "$GRID" 'default|single'
check_int PEER_JOBS "$JOBS" 1 16
check_seed PEER_SEED "$SEED"
check_choice PEER_REUSE "$REUSE" '0|1'
if [[ -n "$JSON_OUT" ]]; then check_output_file --json "$JSON_OUT"; fi
[[ -n "$VENV" ]] || die "PEERS_VENV is set but empty"
command -v python3 >/dev/null || { echo "$SCRIPT: python3 is needed" >&2; exit 1; }
cd "$ROOT"
OUT=target/peers/stonesoup
mkdir -p "$OUT"
if [ ! -x "$VENV/bin/python" ]; then
    python3 -m venv "$VENV"
fi
"$VENV/bin/pip" install -q "stonesoup==1.9.1" numpy scipy
PY="$VENV/bin/python"
cargo build -p estimator --release
BIN="${CARGO_TARGET_DIR:-target}/release/estimator"
PEER=bench/peers/stonesoup_gnn.py

LOAD_BEFORE="$(cut -d' ' -f1-3 /proc/loadavg)"
for scene in "${SCENE_LIST[@]}"; do
    D="$OUT/$scene"
    reuse=0
    if [[ "$REUSE" == 1 ]] && compgen -G "$D/stonesoup/shard*.json" > /dev/null; then reuse=1; fi
    if [[ $reuse == 0 ]]; then rm -rf "$D"; fi
    rm -rf "$D/ours"; mkdir -p "$D/ours" "$D/stonesoup"
    "$BIN" traffic export --scene "$scene" --detections "$D/detections.csv" \
        --truth "$D/truth.csv" --seed "$SEED" 2> "$D/export.txt"
    # The radar parameters, from `estimator traffic list` ("sigma 0.3,0.3 m, P_D 0.9, 8 clutter/scan").
    line="$("$BIN" traffic list | awk -v s="$scene" '$1 == s')"
    SIGMA="$(sed -E 's/.*sigma ([0-9.e+-]+),.*/\1/' <<< "$line")"
    PD="$(sed -E 's/.*P_D ([0-9.e+-]+),.*/\1/' <<< "$line")"
    CLUTTER="$(sed -E 's/.*, ([0-9.e+-]+) clutter\/scan.*/\1/' <<< "$line")"
    echo "$scene: sigma $SIGMA m, P_D $PD, $CLUTTER clutter/scan" >&2
    for algo in ekf imm ycoo-robust; do
        "$BIN" track --algo "$algo" --input "$D/detections.csv" --output "$D/ours/$algo.csv" \
            --meas-sigma-m "$SIGMA" --p-detect "$PD" --clutter-per-scan "$CLUTTER" \
            2> "$D/ours/$algo.stderr"
        "$BIN" track-eval --tracks "$D/ours/$algo.csv" --truth "$D/truth.csv" --json \
            > "$D/ours/$algo.eval.json"
    done
    pids=()
    for ((k = 0; k < JOBS && reuse == 0; k++)); do
        "$PY" "$PEER" track --detections "$D/detections.csv" --out-dir "$D/stonesoup" \
            --meas-sigma-m "$SIGMA" --grid "$GRID" --shard "$k/$JOBS" \
            --json "$D/stonesoup/shard$k.json" 2> "$D/stonesoup/shard$k.stderr" &
        pids+=($!)
    done
    for pid in "${pids[@]}"; do wait "$pid"; done
    for f in "$D"/stonesoup/q*.csv; do
        "$BIN" track-eval --tracks "$f" --truth "$D/truth.csv" --json > "${f%.csv}.eval.json"
    done
done
LOAD_AFTER="$(cut -d' ' -f1-3 /proc/loadavg)"

# Summary: ours and the best Stone Soup configuration per scene, and the GOSPA cross-check.
"$PY" - "$OUT" "$PY" "$PEER" "$LOAD_BEFORE" "$LOAD_AFTER" "${SCENE_LIST[@]}" <<'EOF'
import glob, json, os, re, subprocess, sys, platform
out, py, peer, load0, load1, *scenes = sys.argv[1:]
cpu = "?"
try:
    cpu = next(l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name"))
except Exception:
    pass
summary = {"machine": f"{cpu}, {os.cpu_count()} CPUs, load average {load0} before / {load1} after",
           "scenes": []}
for scene in scenes:
    d = os.path.join(out, scene)
    rows, checks = [], []
    for algo in ("ekf", "imm", "ycoo-robust"):
        err = open(os.path.join(d, "ours", algo + ".stderr")).read()
        m = re.search(r"median ([0-9.]+) us, p99 ([0-9.]+) us", err)
        rows.append({"tracker": f"ours {algo}",
                     "tracks_csv": os.path.join(d, "ours", algo + ".csv"),
                     "eval": json.load(open(os.path.join(d, "ours", algo + ".eval.json"))),
                     "median_s_per_scan": float(m.group(1)) * 1e-6,
                     "p99_s_per_scan": float(m.group(2)) * 1e-6})
    configs = []
    for f in sorted(glob.glob(os.path.join(d, "stonesoup", "shard*.json"))):
        configs += json.load(open(f))
    for c in configs:
        c["eval"] = json.load(open(c["tracks_csv"][:-4] + ".eval.json"))
    configs.sort(key=lambda c: c["eval"]["mean_gospa_m"])
    best = configs[0]
    rows.append({"tracker": f"stonesoup best {best['config']}", "tracks_csv": best["tracks_csv"],
                 "eval": best["eval"], "median_s_per_scan": best["median_s_per_scan"],
                 "p99_s_per_scan": best["p99_s_per_scan"]})
    truth = os.path.join(d, "truth.csv")
    for r in rows:
        if r["tracker"] == "ours ycoo-robust":
            continue
        ss = json.loads(subprocess.run([py, peer, "gospa", "--tracks", r["tracks_csv"], "--truth", truth],
                                       check=True, capture_output=True, text=True).stdout)
        r["stonesoup_gospa"] = ss["mean_gospa_m"]
        ours = r["eval"]["mean_gospa_m"]
        rel = abs(ss["mean_gospa_m"] - ours) / max(abs(ours), 1e-12)
        checks.append(f"  GOSPA cross-check {r['tracker']}: track-eval {ours:.9f} vs Stone Soup "
                      f"GOSPAMetric {ss['mean_gospa_m']:.9f} (relative difference {rel:.1e}; "
                      f"scans {r['eval']['scans']} vs {ss['scans']})")
    ss_med = best["median_s_per_scan"]
    for r in rows[:3]:
        checks.append(f"  {r['tracker']}: {ss_med / max(r['median_s_per_scan'], 1e-12):.0f}x less time "
                      f"per scan (median) than the best Stone Soup configuration")
    grid = [{"config": c["config"], "mean_gospa_m": c["eval"]["mean_gospa_m"],
             "id_switches": c["eval"]["id_switches"], "median_s_per_scan": c["median_s_per_scan"]}
            for c in configs]
    desc = open(os.path.join(d, "export.txt")).read().strip()
    summary["scenes"].append({"name": scene, "description": desc, "rows": rows, "checks": checks,
                              "stonesoup_grid": grid})
with open(os.path.join(out, "summary.json"), "w") as f:
    json.dump(summary, f, indent=1)
EOF
"$PY" "$PEER" table --summary "$OUT/summary.json" | tee "$OUT/table.txt"
if [[ -n "$JSON_OUT" ]]; then cp "$OUT/summary.json" "$JSON_OUT"; fi
