#!/usr/bin/env bash
# bench/sumo/make-scene.sh: a multi-target scene from the SUMO traffic simulator, so that the
# tracker meets traffic nobody tuned for.
#
# 1. a venv under target/sumo-venv (SUMO_VENV) with eclipse-sumo==1.28.0 from PyPI (sumo,
#    netgenerate and tools/randomTrips.py; about 700 MB installed; kept between runs);
# 2. netgenerate (--net): a city grid of --grid x --grid junctions --spacing-m apart (grid), a
#    spider web of --grid rings --spacing-m apart on 6 arms (spider), or a random network of about
#    --grid x --grid junctions 0.6-1.5 x --spacing-m apart (rand); --lanes lanes each way, every
#    junction with a traffic light;
# 3. randomTrips.py: random trips (seed --seed) departing every --period-s seconds from 0 to the
#    end, at least 150 m long, checked against the network (--validate);
# 4. sumo: --step-length 0.1, --lanechange.duration --lanechange-duration-s (3: lane changes
#    take 3 s; 0: SUMO's default, a sideways jump in one step), FCD output (front bumper x, y, angle, speed, type) recorded after
#    --warmup-s seconds for --duration-s seconds;
# 5. `estimator traffic import-fcd`: the FCD seen by the radar (--rate-hz, --meas-sigma-m,
#    --p-detect, --clutter-per-scan, seed --seed, field of view: the vehicles' bounding box),
#    written as the detections and truth CSVs of `estimator traffic export`;
# 6. a summary: vehicles seen, scans, vehicles in view per scan (mean and most), the files.
# Everything lands in target/sumo/NAME/ (net.net.xml, trips.xml, routes.rou.xml, fcd.xml,
# detections.csv, truth.csv, summary.txt, the tools' logs).
#
#   bench/sumo/make-scene.sh [--name grid4] [--net grid] [--grid 4] [--spacing-m 100] [--lanes 2]
#                            [--lanechange-duration-s 3]
#                            [--period-s 1.5] [--warmup-s 200] [--duration-s 120] [--seed 1]
#                            [--rate-hz 10] [--meas-sigma-m 0.5] [--p-detect 0.9]
#                            [--clutter-per-scan 10]
#
# Arguments (checked before anything is built, installed or created; a bad one exits 2):
#   --name              the output folder under target/sumo/ (a file name: [A-Za-z0-9_.-])
#   --net               grid, spider or rand (step 2)
#   --grid              junctions per side (grid), rings (spider), sqrt of the junctions (rand), 2..20
#   --spacing-m         distance between junctions, 20..1000 m
#   --lanes             lanes each way, 1..4
#   --period-s          seconds between two trip departures, 0.05..60 (the defaults give about
#                       55 vehicles in view on average, 70 at most)
#   --lanechange-duration-s  seconds a lane change takes, 0..10 (0: a jump in one step)
#   --warmup-s          simulated seconds before recording, 0..3600 (the network fills up)
#   --duration-s        recorded seconds, 1..3600
#   --seed              seed of netgenerate, randomTrips, sumo and the radar, 0..2147483647
#   --rate-hz, --meas-sigma-m, --p-detect, --clutter-per-scan: the radar, as for
#                       `estimator traffic import-fcd`
# Environment: ESTIMATOR_BIN (our binary; default: the workspace's release build and
# ${CARGO_TARGET_DIR:-target}/release/estimator), SUMO_VENV (default target/sumo-venv).
# Needs python3 with venv and pip reaching PyPI, and cargo unless ESTIMATOR_BIN is set.
SCRIPT=bench/sumo/make-scene.sh
source "$(dirname "${BASH_SOURCE[0]}")/../../launch/lib/prelude.sh"
SUMO_VERSION=1.28.0
VENV=${SUMO_VENV:-target/sumo-venv}
NAME=grid4
NET=grid
GRID=4
SPACING=100
LANES=2
PERIOD=1.5
LANECHANGE=3
WARMUP=200
DURATION=120
SEED=1
RATE=10
SIGMA=0.5
PD=0.9
CLUTTER=10
while [[ $# -gt 0 ]]; do
  case "$1" in
    -h|--help) usage_from_header; exit 0 ;;
    --name) need_value "$@"; NAME="$2"; shift 2 ;;
    --net) need_value "$@"; NET="$2"; shift 2 ;;
    --grid) need_value "$@"; GRID="$2"; shift 2 ;;
    --lanechange-duration-s) need_value "$@"; LANECHANGE="$2"; shift 2 ;;
    --spacing-m) need_value "$@"; SPACING="$2"; shift 2 ;;
    --lanes) need_value "$@"; LANES="$2"; shift 2 ;;
    --period-s) need_value "$@"; PERIOD="$2"; shift 2 ;;
    --warmup-s) need_value "$@"; WARMUP="$2"; shift 2 ;;
    --duration-s) need_value "$@"; DURATION="$2"; shift 2 ;;
    --seed) need_value "$@"; SEED="$2"; shift 2 ;;
    --rate-hz) need_value "$@"; RATE="$2"; shift 2 ;;
    --meas-sigma-m) need_value "$@"; SIGMA="$2"; shift 2 ;;
    --p-detect) need_value "$@"; PD="$2"; shift 2 ;;
    --clutter-per-scan) need_value "$@"; CLUTTER="$2"; shift 2 ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
done
check_name --name "$NAME" 64
check_choice --net "$NET" 'grid|spider|rand'
check_int --grid "$GRID" 2 20
check_number --lanechange-duration-s "$LANECHANGE" 0 10
check_number --spacing-m "$SPACING" 20 1000
check_int --lanes "$LANES" 1 4
check_number --period-s "$PERIOD" 0.05 60
check_number --warmup-s "$WARMUP" 0 3600
check_number --duration-s "$DURATION" 1 3600
check_int --seed "$SEED" 0 2147483647
check_number --rate-hz "$RATE" ">0" 1000
check_number --meas-sigma-m "$SIGMA" 0 1000
check_number --p-detect "$PD" 0 1
check_number --clutter-per-scan "$CLUTTER" 0 100000
if [[ -n "${ESTIMATOR_BIN:-}" ]]; then
  [[ -x "$ESTIMATOR_BIN" && ! -d "$ESTIMATOR_BIN" ]] \
    || die "ESTIMATOR_BIN '$ESTIMATOR_BIN' is not an executable file"
fi
command -v python3 >/dev/null || { echo "$SCRIPT: python3 is needed" >&2; exit 1; }
OUT=target/sumo/$NAME
check_out_dir --name "$ROOT/$OUT"

cd "$ROOT"
if [[ -n "${ESTIMATOR_BIN:-}" ]]; then
  BIN="$ESTIMATOR_BIN"
else
  cargo build --release --workspace --bins --locked
  BIN="${CARGO_TARGET_DIR:-target}/release/estimator"
fi

# SUMO, installed once per venv.
if [[ ! -x "$VENV/bin/python" ]]; then
  python3 -m venv "$VENV"
fi
if [[ "$("$VENV/bin/pip" show eclipse-sumo 2>/dev/null | awk '/^Version:/ { print $2 }')" != "$SUMO_VERSION" ]]; then
  "$VENV/bin/pip" install -q "eclipse-sumo==$SUMO_VERSION"
fi
SUMO_HOME="$("$VENV/bin/python" -c 'import sumo; print(sumo.SUMO_HOME)')"
export SUMO_HOME
mkdir -p "$OUT"
END=$(awk -v w="$WARMUP" -v d="$DURATION" 'BEGIN { print w + d }')

case "$NET" in
  grid) SHAPE=(--grid --grid.number "$GRID" --grid.length "$SPACING") ;;
  spider) SHAPE=(--spider --spider.arm-number 6 --spider.circle-number "$GRID"
    --spider.space-radius "$SPACING") ;;
  rand) SHAPE=(--rand --rand.iterations $((GRID * GRID * 2))
    --rand.min-distance "$(awk -v s="$SPACING" 'BEGIN { print 0.6 * s }')"
    --rand.max-distance "$(awk -v s="$SPACING" 'BEGIN { print 1.5 * s }')") ;;
esac
LANECHANGE_ARGS=()
if [[ "$(awk -v d="$LANECHANGE" 'BEGIN { print (d > 0) }')" == 1 ]]; then
  LANECHANGE_ARGS=(--lanechange.duration "$LANECHANGE")
fi
"$VENV/bin/netgenerate" "${SHAPE[@]}" \
  --default.lanenumber "$LANES" --default-junction-type traffic_light --seed "$SEED" \
  -o "$OUT/net.net.xml" > "$OUT/netgenerate.log" 2>&1
"$VENV/bin/python" "$SUMO_HOME/tools/randomTrips.py" -n "$OUT/net.net.xml" \
  -o "$OUT/trips.xml" -r "$OUT/routes.rou.xml" --seed "$SEED" --period "$PERIOD" \
  -b 0 -e "$END" --min-distance 150 --validate > "$OUT/randomTrips.log" 2>&1
"$VENV/bin/sumo" -n "$OUT/net.net.xml" -r "$OUT/routes.rou.xml" --seed "$SEED" \
  --step-length 0.1 "${LANECHANGE_ARGS[@]}" --begin 0 --end "$END" \
  --fcd-output "$OUT/fcd.xml" --fcd-output.attributes x,y,angle,speed,type \
  --device.fcd.begin "$WARMUP" --precision 3 --no-step-log true \
  > "$OUT/sumo.log" 2>&1 || { cat "$OUT/sumo.log" >&2; exit 1; }

"$BIN" traffic import-fcd --fcd "$OUT/fcd.xml" --detections "$OUT/detections.csv" \
  --truth "$OUT/truth.csv" --rate-hz "$RATE" --meas-sigma-m "$SIGMA" --p-detect "$PD" \
  --clutter-per-scan "$CLUTTER" --seed "$SEED" --begin-s "$WARMUP" 2> "$OUT/import.log" \
  || { cat "$OUT/import.log" >&2; exit 1; }

# Vehicles seen, scans, vehicles in view per scan, from the truth CSV (t,id,...).
{
  echo "SUMO $SUMO_VERSION: $NET $GRID, ${SPACING} m, $LANES lanes, lane changes over" \
    "${LANECHANGE} s, a trip every ${PERIOD} s, seed $SEED; recorded ${WARMUP}-${END} s"
  cat "$OUT/import.log"
  awk -F, 'NR > 1 { ids[$2] = 1; n[$1]++ }
    END {
      for (t in n) { k++; s += n[t]; if (n[t] > m) m = n[t] }
      printf "%d vehicles seen, %d scans with vehicles, %.1f in view per scan on average, %d at most\n",
        length(ids), k, s / k, m
    }' "$OUT/truth.csv"
  ls -l "$OUT"/fcd.xml "$OUT"/detections.csv "$OUT"/truth.csv
} | tee "$OUT/summary.txt"
