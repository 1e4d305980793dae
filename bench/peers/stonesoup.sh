#!/usr/bin/env bash
# bench/peers/stonesoup.sh: the Stone Soup yardstick for the multi-target tracker, end to end.
#
# 1. a venv under target/peers-venv (PEERS_VENV) with stonesoup==1.9.1 (and numpy, scipy) from
#    PyPI;
# 2. `estimator traffic export` of each scene (seed PEER_SEED, default 1): detections and truth;
#    the scene's radar (sigma, P_D, clutter per scan) from the export's description line;
# 3. ours: `estimator track FLAGS` for every entry NAME=FLAGS of --ours, with the scene's radar
#    parameters, then `estimator track-eval --json`;
# 4. Stone Soup: bench/peers/stonesoup_peer.py, a CV Kalman filter, MultiMeasurementInitiator and
#    UpdateTimeStepsDeleter with two associations, each tuned on its own grid:
#      GNN  (GNNWith2DAssignment, Mahalanobis DistanceHypothesiser, MultiTargetTracker):
#           q {0.5, 2, 8} x gate {chi2 99 %, 99.9 %} x min_points {2, 3} x deleter {3, 5};
#      JPDA (JPDA, PDAHypothesiser with the scene's P_D and clutter density, prob_gate 0.99,
#           MultiTargetMixtureTracker): q {0.5, 2, 8} x min_points {2, 3} x deleter {3, 5};
#    in PEER_JOBS parallel shards (default 2); each configuration scored with
#    `estimator track-eval`, the best (lowest mean GOSPA) of each association reported;
# 5. cross-check: Stone Soup's own GOSPAMetric on the best Stone Soup tracks and on ours, beside
#    track-eval's number (they must agree to ~1e-6 relative);
# 6. the table: per scene, ours and Stone Soup's best GNN and best JPDA (mean GOSPA and its
#    localisation / missed / false parts, id switches, fragmentations, median and p99 ms per
#    scan), the ratio of the first --ours entry's GOSPA to the better Stone Soup association's,
#    and the per-scan time ratio; the machine (CPU, cores, load average before/after) and date.
# Everything lands in target/peers/stonesoup/ (summary.json, table.txt, the CSVs).
#
#   bench/peers/stonesoup.sh [--scenes crossing,highway] [--ours LIST] [--json F]
#                            [--grid default|single] [--jpda-grid default|single]
#
# Arguments (checked before anything is created or installed; a bad one exits 2):
#   --scenes     comma-separated scene names as `estimator traffic list` prints them (a listed
#                family NAME-N takes NAME-<digits>); checked against the binary's list as soon
#                as the binary is there (with ESTIMATOR_BIN: before anything else happens)
#   --ours       our configurations, 'NAME=FLAGS;NAME=FLAGS...' (PEER_OURS): FLAGS are extra
#                `estimator track` arguments split at spaces, empty for the binary's defaults;
#                @FOV@ in FLAGS becomes the scene's field of view XMIN,XMAX,YMIN,YMAX. The
#                first entry is the one compared with Stone Soup in the ratios. Default:
#                'default=;imm-gnn=--algo imm --association gnn;ekf-gnn=--algo ekf --association gnn'
#   --json       also copy the summary JSON to F
#   --grid       the Stone Soup tuning grids (default: GNN 24, JPDA 12 configurations) or one
#                configuration each (single)
#   --jpda-grid  the JPDA grid alone (default: as --grid); JPDA is about 10x slower per scan
# Environment: ESTIMATOR_BIN (our binary; default: the workspace's release build and
# target/release/estimator), PEER_JOBS (parallel Stone Soup shards, default 2), PEER_SEED (scan
# seed, default 1), PEER_BUDGET_S (stop a Stone Soup configuration after this many seconds and
# report it unfinished, default 1800, 0 = no limit: Stone Soup's JPDA enumerates every joint
# hypothesis, so a scene with many vehicles in view does not finish), PEER_REUSE=1 (keep the
# Stone Soup tracks of a previous run with the same grids, seed and budget and only rerun ours
# and the scoring).
# The scene's field of view (for the JPDA clutter density and @FOV@) is read from the scene's
# description when it states one ("fov X0,X1,Y0,Y1"), else it is the bounding box of all the
# scene's detections (clutter is uniform over the field of view; summary.json says which).
# Needs python3 with venv and pip reaching PyPI, and cargo unless ESTIMATOR_BIN is set.
SCRIPT=bench/peers/stonesoup.sh
source "$(dirname "${BASH_SOURCE[0]}")/../../launch/lib/prelude.sh"
VENV=${PEERS_VENV:-target/peers-venv}
SCENES=crossing,highway
OURS=${PEER_OURS:-'default=;imm-gnn=--algo imm --association gnn;ekf-gnn=--algo ekf --association gnn'}
OURS_FROM=PEER_OURS
JSON_OUT=""
GRID=default
JPDA_GRID=""
JOBS=${PEER_JOBS:-2}
SEED=${PEER_SEED:-1}
BUDGET=${PEER_BUDGET_S:-1800}
REUSE=${PEER_REUSE:-0}
while [[ $# -gt 0 ]]; do
  case "$1" in
    -h|--help) usage_from_header; exit 0 ;;
    --scenes) need_value "$@"; SCENES="$2"; shift 2 ;;
    --ours) need_value "$@"; OURS="$2"; OURS_FROM=--ours; shift 2 ;;
    --json) need_value "$@"; JSON_OUT="$2"; shift 2 ;;
    --grid) need_value "$@"; GRID="$2"; shift 2 ;;
    --jpda-grid) need_value "$@"; JPDA_GRID="$2"; shift 2 ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
done
_split_list --scenes "$SCENES"
SCENE_LIST=("${_ITEMS[@]}")
for s in "${SCENE_LIST[@]}"; do check_name --scenes "$s"; done
check_choice --grid "$GRID" 'default|single'
JPDA_GRID=${JPDA_GRID:-$GRID}
check_choice --jpda-grid "$JPDA_GRID" 'default|single'
check_int PEER_JOBS "$JOBS" 1 16
check_seed PEER_SEED "$SEED"
check_int PEER_BUDGET_S "$BUDGET" 0 604800
check_choice PEER_REUSE "$REUSE" '0|1'
if [[ -n "$JSON_OUT" ]]; then check_output_file --json "$JSON_OUT"; fi
[[ -n "$VENV" ]] || die "PEERS_VENV is set but empty"

# --ours: NAME=FLAGS entries separated by ';'. The script passes the input, output and radar
# flags itself, so an entry must not.
[[ -n "$OURS" ]] || die "$OURS_FROM needs at least one entry"
[[ "$OURS" != \;* && "$OURS" != *\; && "$OURS" != *\;\;* ]] \
  || die "$OURS_FROM '$OURS' has an empty entry"
IFS=';' read -r -a OURS_ENTRIES <<< "$OURS"
OURS_NAMES=(); OURS_FLAGS=()
for e in "${OURS_ENTRIES[@]}"; do
  [[ "$e" == *=* ]] || die "$OURS_FROM entry '$e': expected NAME=FLAGS (FLAGS may be empty)"
  name="${e%%=*}"; flags="${e#*=}"
  check_name "$OURS_FROM" "$name"
  for n in "${OURS_NAMES[@]}"; do
    [[ "$n" != "$name" ]] || die "$OURS_FROM: the name '$name' is given twice"
  done
  read -r -a words <<< "$flags"
  for w in "${words[@]}"; do
    [[ "$w" =~ ^[A-Za-z0-9_.,:=@+-]+$ ]] \
      || die "$OURS_FROM entry '$name': '$w' may contain only letters, digits and _.,:=@+-"
    case "$w" in
      --input|--input=*|--output|--output=*|--meas-sigma-m*|--p-detect*|--clutter-per-scan*)
        die "$OURS_FROM entry '$name': '$w' is set by the script" ;;
    esac
  done
  [[ ${#words[@]} == 0 || "${words[0]}" == --* ]] \
    || die "$OURS_FROM entry '$name': FLAGS must start with an option (got '${words[0]}')"
  OURS_NAMES+=("$name"); OURS_FLAGS+=("$flags")
done

if [[ -n "${ESTIMATOR_BIN:-}" ]]; then
  [[ -x "$ESTIMATOR_BIN" && ! -d "$ESTIMATOR_BIN" ]] \
    || die "ESTIMATOR_BIN '$ESTIMATOR_BIN' is not an executable file"
fi

# The scenes the binary lists: the first word of each line of `estimator traffic list`.
check_scenes() {
  local listed s n ok
  listed="$("$1" traffic list | awk '{ print $1 }')"
  for s in "${SCENE_LIST[@]}"; do
    ok=0
    while IFS= read -r n; do
      if [[ "$s" == "$n" ]]; then ok=1; fi
      if [[ "$n" == *-N && "$s" =~ ^${n%-N}-[0-9]+$ ]]; then ok=1; fi
    done <<< "$listed"
    [[ $ok == 1 ]] || die "--scenes: unknown scene '$s' (estimator traffic list: $(tr '\n' ' ' <<< "$listed"))"
  done
}
if [[ -n "${ESTIMATOR_BIN:-}" ]]; then
  BIN="$ESTIMATOR_BIN"
  check_scenes "$BIN"
fi
command -v python3 >/dev/null || { echo "$SCRIPT: python3 is needed" >&2; exit 1; }
cd "$ROOT"
if [[ -z "${ESTIMATOR_BIN:-}" ]]; then
  cargo build --release --workspace --bins --locked
  BIN="${CARGO_TARGET_DIR:-target}/release/estimator"
  check_scenes "$BIN"
fi
OUT=target/peers/stonesoup
mkdir -p "$OUT"
if [ ! -x "$VENV/bin/python" ]; then
    python3 -m venv "$VENV"
fi
"$VENV/bin/pip" install -q "stonesoup==1.9.1" numpy scipy
PY="$VENV/bin/python"
PEER=bench/peers/stonesoup_peer.py

# A number from the scene's description line ("sigma 0.3,0.3 m, P_D 0.9, 8 clutter/scan").
radar_field() {
  local v
  v="$(sed -nE "s|.*$1.*|\\1|p" <<< "$2")"
  [[ -n "$v" ]] || { echo "$SCRIPT: no '$3' in the scene description: $2" >&2; exit 1; }
  echo "$v"
}

LOAD_BEFORE="$(cut -d' ' -f1-3 /proc/loadavg)"
DATE="$(date -u '+%Y-%m-%d %H:%M UTC')"
for scene in "${SCENE_LIST[@]}"; do
    D="$OUT/$scene"
    stamp="gnn=$GRID jpda=$JPDA_GRID seed=$SEED budget=$BUDGET"
    reuse=0
    if [[ "$REUSE" == 1 && -f "$D/stonesoup/grid.txt" ]] \
        && [[ "$(cat "$D/stonesoup/grid.txt")" == "$stamp" ]]; then reuse=1; fi
    if [[ $reuse == 0 ]]; then rm -rf "$D"; fi
    rm -rf "$D/ours"; mkdir -p "$D/ours" "$D/stonesoup"
    "$BIN" traffic export --scene "$scene" --detections "$D/detections.csv" \
        --truth "$D/truth.csv" --seed "$SEED" 2> "$D/export.txt"
    desc="$(cat "$D/export.txt")"
    SIGMA="$(radar_field 'sigma ([0-9.e+-]+),.*' "$desc" sigma)"
    PD="$(radar_field 'P_D ([0-9.e+-]+),.*' "$desc" P_D)"
    CLUTTER="$(radar_field ', ([0-9.e+-]+) clutter/scan.*' "$desc" 'clutter/scan')"
    # The field of view: stated in the description, else the detections' bounding box.
    FOV="$(sed -nE 's/.*[Ff][Oo][Vv][ :=]+\[?(-?[0-9.e+]+)[ ,.]+(-?[0-9.e+]+)[ ,]+(-?[0-9.e+]+)[ ,.]+(-?[0-9.e+]+).*/\1,\2,\3,\4/p' <<< "$desc")"
    FOV_SOURCE="stated in the scene description"
    if [[ -z "$FOV" ]]; then
        FOV="$(awk -F, '!/^#/ && $2 != "" && $2 != "x_meas" && tolower($2) != "nan" {
                x = $2 + 0; y = $3 + 0
                if (n++ == 0) { x0 = x1 = x; y0 = y1 = y }
                if (x < x0) x0 = x; if (x > x1) x1 = x; if (y < y0) y0 = y; if (y > y1) y1 = y }
            END { if (n) printf "%.3f,%.3f,%.3f,%.3f", x0, x1, y0, y1 }' "$D/detections.csv")"
        FOV_SOURCE="bounding box of the scene's detections"
    fi
    [[ -n "$FOV" ]] || { echo "$SCRIPT: $scene: no detections to bound the field of view" >&2; exit 1; }
    DENSITY="$(awk -v c="$CLUTTER" -v f="$FOV" 'BEGIN { split(f, b, ",")
        a = (b[2] - b[1]) * (b[4] - b[3]); printf "%.9g", (c > 0 ? c / a : 1e-12) }')"
    echo "$scene: sigma $SIGMA m, P_D $PD, $CLUTTER clutter/scan, FOV $FOV ($FOV_SOURCE)," \
         "clutter density $DENSITY /m^2" >&2
    printf '%s\n%s\n%s\n%s\n%s\n%s\n' "$SIGMA" "$PD" "$CLUTTER" "$FOV" "$FOV_SOURCE" "$DENSITY" \
        > "$D/radar.txt"
    for i in "${!OURS_NAMES[@]}"; do
        name="${OURS_NAMES[$i]}"; flags="${OURS_FLAGS[$i]//@FOV@/$FOV}"
        read -r -a words <<< "$flags"
        printf '%s\n' "$flags" > "$D/ours/$name.flags"
        "$BIN" track "${words[@]}" --input "$D/detections.csv" --output "$D/ours/$name.csv" \
            --meas-sigma-m "$SIGMA" --p-detect "$PD" --clutter-per-scan "$CLUTTER" \
            2> "$D/ours/$name.stderr" \
            || { echo "$SCRIPT: $scene: estimator track $flags failed:" >&2
                 sed 's/^/  /' "$D/ours/$name.stderr" >&2; exit 1; }
        "$BIN" track-eval --tracks "$D/ours/$name.csv" --truth "$D/truth.csv" --json \
            > "$D/ours/$name.eval.json"
    done
    if [[ $reuse == 0 ]]; then
        rm -f "$D/stonesoup/grid.txt"
        for assoc in gnn jpda; do
            g=$GRID; if [[ $assoc == jpda ]]; then g=$JPDA_GRID; fi
            pids=()
            for ((k = 0; k < JOBS; k++)); do
                "$PY" "$PEER" track --association "$assoc" --detections "$D/detections.csv" \
                    --out-dir "$D/stonesoup" --meas-sigma-m "$SIGMA" --p-detect "$PD" \
                    --clutter-density "$DENSITY" --grid "$g" --shard "$k/$JOBS" \
                    --budget-s "$BUDGET" --json "$D/stonesoup/$assoc-shard$k.json" \
                    2> "$D/stonesoup/$assoc-shard$k.stderr" &
                pids+=($!)
            done
            for pid in "${pids[@]}"; do wait "$pid"; done
            cat "$D/stonesoup/$assoc"-shard*.stderr >&2
        done
        echo "$stamp" > "$D/stonesoup/grid.txt"
    fi
    for f in "$D"/stonesoup/*_q*.csv; do
        "$BIN" track-eval --tracks "$f" --truth "$D/truth.csv" --json > "${f%.csv}.eval.json"
    done
done
LOAD_AFTER="$(cut -d' ' -f1-3 /proc/loadavg)"

"$PY" "$PEER" summarize --out-dir "$OUT" --python "$PY" --date "$DATE" \
    --load-before "$LOAD_BEFORE" --load-after "$LOAD_AFTER" \
    --grid "gnn $GRID, jpda $JPDA_GRID, budget ${BUDGET} s per configuration" \
    --ours "$(IFS=,; echo "${OURS_NAMES[*]}")" --scenes "$(IFS=,; echo "${SCENE_LIST[*]}")"
"$PY" "$PEER" table --summary "$OUT/summary.json" | tee "$OUT/table.txt"
if [[ -n "$JSON_OUT" ]]; then cp "$OUT/summary.json" "$JSON_OUT"; fi
