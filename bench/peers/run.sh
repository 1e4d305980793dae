#!/usr/bin/env bash
# bench/peers/run.sh: the FilterPy yardstick, end to end.
#
# 1. a venv under target/peers-venv (PEERS_VENV) with filterpy and numpy from PyPI;
# 2. `estimator matrix --export-csv`: the radar CSVs (t,x_meas,y_meas + truth) of every
#    (rate, noise, scenario, run) of the matrix, rates PEER_RATES (default 10,20,100: FilterPy in
#    CPython needs about 0.2 ms (EKF) and 0.6 ms (IMM) per sample, so 1000 Hz takes minutes);
# 3. `estimator matrix --json` on the same samples (same --runs, --rates, seed);
# 4. bench/peers/filterpy_peer.py: FilterPy EKF (CTRV) and IMM (CV + CT) on the CSVs, printed
#    beside ours; everything lands in target/peers/ (comparison.txt, ours.json, filterpy.json).
#
#   bench/peers/run.sh [--rates HZ,..] [--runs N]
#   PEER_RATES=10,20,100,1000 PEER_RUNS=2 bench/peers/run.sh      (the same, from the environment)
#
# Arguments (checked before anything is created, installed or built; a bad one exits 2):
#   --rates / PEER_RATES   comma-separated radar rates, each 1..10000 Hz
#   --runs / PEER_RUNS     Monte Carlo runs per cell, integer 1..1000
# Needs python3 with venv and pip reaching PyPI, and cargo.
SCRIPT=bench/peers/run.sh
source "$(dirname "${BASH_SOURCE[0]}")/../../launch/lib/prelude.sh"
VENV=${PEERS_VENV:-target/peers-venv}
RATES=${PEER_RATES:-10,20,100}
RUNS=${PEER_RUNS:-1}
RATES_FROM=PEER_RATES; RUNS_FROM=PEER_RUNS
while [[ $# -gt 0 ]]; do
  case "$1" in
    -h|--help) usage_from_header; exit 0 ;;
    --rates) need_value "$@"; RATES="$2"; RATES_FROM=--rates; shift 2 ;;
    --runs) need_value "$@"; RUNS="$2"; RUNS_FROM=--runs; shift 2 ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
done
check_number_list "$RATES_FROM" "$RATES" 1 10000
check_int "$RUNS_FROM" "$RUNS" 1 1000
[[ -n "$VENV" ]] || die "PEERS_VENV is set but empty"
command -v python3 >/dev/null || { echo "$SCRIPT: python3 is needed (docs/requirements.md)" >&2; exit 1; }
cd "$ROOT"
OUT=target/peers
mkdir -p "$OUT"
if [ ! -x "$VENV/bin/python" ]; then
    python3 -m venv "$VENV"
fi
"$VENV/bin/pip" install -q "filterpy==2.0.0" numpy
cargo build --release --workspace --bins --locked
BIN="${CARGO_TARGET_DIR:-target}/release/estimator"
rm -rf "$OUT/csv"
"$BIN" matrix --runs "$RUNS" --rates "$RATES" --export-csv "$OUT/csv"
"$BIN" matrix --runs "$RUNS" --rates "$RATES" --json "$OUT/ours.json" > "$OUT/ours.txt"
"$VENV/bin/python" bench/peers/filterpy_peer.py --csv-dir "$OUT/csv" --ours "$OUT/ours.json" \
    --json "$OUT/filterpy.json" | tee "$OUT/comparison.txt"
