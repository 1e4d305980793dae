#!/usr/bin/env bash
# launch/two-hosts.sh: the pipeline across two hosts over zenoh, emulated on this machine by two
# network namespaces joined by a veth pair.
#
#   launch/two-hosts.sh [--duration S] [--rate-hz HZ] [--estimators ekf,ycoo-robust] [--json F]
#                       [--link-fault] [--gateway-restart] [--scenario S] [--run-id R]
#                       [--max-age-ms MS] [--out DIR] [--no-build]
#
# Radar host (namespace ycoo-R-a, 10.77.0.1/30): sensor-emulator and an export gateway, iceoryx2
# run id R-radar. Track host (namespace ycoo-R-b, 10.77.0.2/30): an import gateway (listening on
# tcp/10.77.0.2:7447), the estimators and the monitor, run id R-track. /dev/shm is shared between
# network namespaces, so the two sides use different run ids: they communicate only through
# zenoh (keys ycoo/R/radar, ycoo/R/truth, ycoo/R/emulator-status). The addresses exist only inside
# the two namespaces.
#
# Start order (no lost first samples): monitor and estimators; the import gateway waits for their
# radar subscribers before subscribing on zenoh; the export gateway waits for that match before
# subscribing locally; the emulator waits for the export's subscriber.
# --link-fault sets the veth down for 1 s at a quarter of the run; --gateway-restart kills the
# export gateway (SIGKILL) at two thirds of the run and starts it again 0.3 s later. Samples that
# arrive more than --max-age-ms after the export stamped them (the backlog TCP delivers after a
# link fault) are not republished but counted as stale (default 50; 0 = off).
#
# Report: completeness (every radar sample answered by every estimator, and every missing one
# explained by the gateways' counts), link latency (import minus export CLOCK_REALTIME) beside the
# monitor's radar-publish -> estimate latency (across the hosts, so by the payloads'
# CLOCK_REALTIME stamps: `latency_clock` "realtime-cross-host") and the local pipeline's (import
# republish -> estimate), deadline misses, CPU on both sides. --json F writes it (atomically) as
# {"complete":..,"complete_except_gateway_gap":..,"radar_samples":N,"forwarded":N,
#  "dropped_by_gateway":N,"estimators":{NAME:{"estimates":N,"missing":N,"latency_us":{..}}},..}.
# Output in out/two-hosts/<run-id>/ (--out): the JSON report, each process's log, the gateway
# summaries, the monitor's report.json. The namespaces, the processes and the run's iceoryx2
# resources are removed on exit, also on failure or Ctrl-C.
#
# Exit code: 0 when complete except for the explained gateway gap and every process ended
# cleanly; 1 otherwise; 2 for bad arguments; 3 when this machine cannot create network
# namespaces (not root, no `ip`), before anything is created.
#
# Arguments (checked before anything is created or started; a bad one exits 2). --estimators
# (comma-separated ALGO or NAME=ALGO, default ekf,ycoo-robust) and --scenario (default
# lane_change) are checked after the build (its log in a temporary file) by
# `pipeline-launch --check-only`, with the run's rate and duration; this script checks the rest:
#   --duration     seconds, > 0 and <= 3600 (default 10; >= 3 with a fault)
#   --rate-hz      radar rate, 1..10000 Hz (default 1000)
#   --json         output file (its directory must exist)
#   --run-id       1-26 characters of [A-Za-z0-9_-] (default 2h-PID); -radar / -track are added
#   --max-age-ms   0..60000 (default 50)
#   --out          a directory (created; must not be an existing file)
SCRIPT=two-hosts.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib/prelude.sh"
DURATION=10
RATE_HZ=1000
ESTIMATORS=ekf,ycoo-robust
JSON=""
LINK_FAULT=0
GW_RESTART=0
BUILD=1
SCENARIO=lane_change
RUN_ID="2h-$$"
MAX_AGE_MS=50
OUT=""
PORT=7447

while [[ $# -gt 0 ]]; do
  case "$1" in
    --no-build) BUILD=0; shift; continue ;;
    --link-fault) LINK_FAULT=1; shift; continue ;;
    --gateway-restart) GW_RESTART=1; shift; continue ;;
    -h|--help) usage_from_header; exit 0 ;;
    --duration|--rate-hz|--estimators|--json|--scenario|--run-id|--max-age-ms|--out) need_value "$@" ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
  case "$1" in
    --duration) check_number "$1" "$2" '>0' 3600; DURATION="$2" ;;
    --rate-hz) check_number "$1" "$2" 1 10000; RATE_HZ="$2" ;;
    --estimators) ESTIMATORS="$2" ;;
    --json) check_output_file "$1" "$2"; JSON="$2" ;;
    --scenario) SCENARIO="$2" ;;
    --run-id) check_run_id "$1" "$2"; RUN_ID="$2" ;;
    --max-age-ms) check_number "$1" "$2" 0 60000; MAX_AGE_MS="$2" ;;
    --out) check_out_dir "$1" "$2"; OUT="$2" ;;
  esac
  shift 2
done
(( ${#RUN_ID} <= RUN_ID_MAX - 6 )) || die "--run-id '$RUN_ID': at most $((RUN_ID_MAX - 6)) characters (-radar is added)"
if (( LINK_FAULT || GW_RESTART )); then
  awk -v d="$DURATION" 'BEGIN { exit !(d >= 3) }' || die "--duration $DURATION: a fault needs at least 3 s"
fi

TARGET_DIR="${CARGO_TARGET_DIR:-$ROOT/target}"
BIN="$TARGET_DIR/release"
BINARIES=(gateway sensor-emulator estimator-run monitor pipeline-launch)
if [[ $BUILD == 1 ]]; then
  BUILD_LOG="$(mktemp "${TMPDIR:-/tmp}/two-hosts-build.XXXXXX")"
  cargo_build_workspace release "$BUILD_LOG"
  rm -f "$BUILD_LOG"
fi
need_binaries "$BIN" "${BINARIES[@]}"
# The estimators and the scenario of the track host, checked as a run of the launcher would be.
check_with "$BIN/pipeline-launch" --check-only --estimators "$ESTIMATORS" --scenario "$SCENARIO" \
  --rate-hz "$RATE_HZ" --duration "$DURATION"
split_estimators "$ESTIMATORS"

# The environment, before anything is created.
skip() { echo "$SCRIPT: SKIP: $*" >&2; exit 3; }
[[ $(id -u) == 0 ]] || skip "network namespaces need root"
command -v ip >/dev/null 2>&1 || skip "no 'ip' command (iproute2)"
command -v python3 >/dev/null 2>&1 || { echo "$SCRIPT: python3 is needed for the report" >&2; exit 1; }
OUT="${OUT:-$ROOT/out/two-hosts/$RUN_ID}"
mkdir -p "$OUT"

RUN_A="$RUN_ID-radar"
RUN_B="$RUN_ID-track"
NS_A="ycoo-$RUN_ID-a"
NS_B="ycoo-$RUN_ID-b"
HASH="$(printf '%s' "$RUN_ID" | cksum | awk '{ printf "%06x", $1 % 16777216 }')"
VETH_A="yva$HASH"
VETH_B="yvb$HASH"
ADDR_A=10.77.0.1
ADDR_B=10.77.0.2
ENDPOINT="tcp/$ADDR_B:$PORT"
SERVICES=radar,truth,emulator-status
PIDS=()
NETNS_MADE=0

log() { echo "$SCRIPT: $*" >&2; }

cleanup() {
  local rc=$? pid i
  trap - EXIT INT TERM
  for pid in "${PIDS[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
  for i in $(seq 50); do
    local alive=0
    for pid in "${PIDS[@]}"; do kill -0 "$pid" 2>/dev/null && alive=1; done
    (( alive )) || break
    sleep 0.1
  done
  for pid in "${PIDS[@]}"; do kill -KILL "$pid" 2>/dev/null || true; done
  wait 2>/dev/null || true
  if (( NETNS_MADE )); then
    ip netns del "$NS_A" 2>/dev/null || true
    ip netns del "$NS_B" 2>/dev/null || true
    ip link del "$VETH_A" 2>/dev/null || true
  fi
  "$BIN/gateway" --run-id "$RUN_A" --clean-stale >/dev/null 2>&1 || true
  "$BIN/gateway" --run-id "$RUN_B" --clean-stale >/dev/null 2>&1 || true
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

# --- the two hosts -----------------------------------------------------------------------------
for ns in "$NS_A" "$NS_B"; do
  ! ip netns list | awk '{print $1}' | grep -qx "$ns" || { log "namespace $ns exists already (another run with this id?)"; exit 1; }
done
NETNS_MADE=1
if ! ip netns add "$NS_A" 2>"$OUT/netns.err"; then
  NETNS_MADE=0; skip "cannot create a network namespace: $(cat "$OUT/netns.err")"
fi
ip netns add "$NS_B"
ip link add "$VETH_A" type veth peer name "$VETH_B"
ip link set "$VETH_A" netns "$NS_A"
ip link set "$VETH_B" netns "$NS_B"
ip -n "$NS_A" addr add "$ADDR_A/30" dev "$VETH_A"
ip -n "$NS_B" addr add "$ADDR_B/30" dev "$VETH_B"
for ns in "$NS_A" "$NS_B"; do ip -n "$ns" link set lo up; done
ip -n "$NS_A" link set "$VETH_A" up
ip -n "$NS_B" link set "$VETH_B" up
log "hosts: $NS_A ($ADDR_A, run $RUN_A) <-> $NS_B ($ADDR_B, run $RUN_B); out $OUT"

# start LABEL NS PROGRAM ARGS...: runs PROGRAM inside NS with its output in OUT/LABEL.{log,stdout}
# and the namespace's host label (YCOO_HOST_LABEL: the two "hosts" share /etc/machine-id and the
# hostname, so the label is what gives each its own host id on the wire).
start() {
  local label="$1" ns="$2" host=track-host; shift 2
  [[ $ns == "$NS_A" ]] && host=radar-host
  ip netns exec "$ns" env YCOO_HOST_LABEL="$host" "$@" >"$OUT/$label.stdout" 2>"$OUT/$label.log" &
  PIDS+=("$!")
  LAST_PID=$!
}

# wait_log PID FILE TEXT SECONDS: until FILE contains TEXT (exit 1 if PID ends or after SECONDS).
wait_log() {
  local pid="$1" file="$2" text="$3" n=$(( $4 * 20 ))
  while (( n-- > 0 )); do
    grep -q -- "$text" "$file" 2>/dev/null && return 0
    kill -0 "$pid" 2>/dev/null || { log "$(basename "$file" .log) ended before '$text':"; tail -20 "$file" >&2; exit 1; }
    sleep 0.05
  done
  log "timed out waiting for '$text' in $file:"; tail -20 "$file" >&2 || true
  exit 1
}

CPU_EST=$(cpu_default 1)
EST_NAMES_CSV="$(IFS=,; echo "${EST_NAMES[*]}")"
TIMEOUT_S=$(awk -v d="$DURATION" 'BEGIN { printf "%d", d + 60 }')

# --- track host: monitor, estimators, import gateway ---------------------------------------------
start monitor "$NS_B" "$BIN/monitor" --run-id "$RUN_B" --out "$OUT" --expect-estimators "$EST_NAMES_CSV" \
  --rate-hz "$RATE_HZ" --quiet --timeout-s "$TIMEOUT_S" --cpu 0
MONITOR_PID=$LAST_PID
EST_PIDS=()
for i in "${!EST_NAMES[@]}"; do
  start "estimator-${EST_NAMES[$i]}" "$NS_B" "$BIN/estimator-run" --algo "${EST_ALGOS[$i]}" \
    --name "${EST_NAMES[$i]}" --run-id "$RUN_B" --rate-hz "$RATE_HZ" --scenario "$SCENARIO" --cpu "$CPU_EST"
  EST_PIDS+=("$LAST_PID")
done
start gateway-import "$NS_B" "$BIN/gateway" --direction import --run-id "$RUN_B" --key-run "$RUN_ID" \
  --services "$SERVICES" --endpoint "$ENDPOINT" --listen --wait-for-subscribers $(( ${#EST_NAMES[@]} + 1 )) \
  --max-age-ms "$MAX_AGE_MS" --local-latency --host-label track-host --summary-out "$OUT/gateway-import.json"
IMPORT_PID=$LAST_PID
wait_log "$IMPORT_PID" "$OUT/gateway-import.log" "import running" 30

# --- radar host: export gateway, emulator ---------------------------------------------------------
start_export() {
  start "gateway-export$1" "$NS_A" "$BIN/gateway" --direction export --run-id "$RUN_A" --key-run "$RUN_ID" \
    --services "$SERVICES" --endpoint "$ENDPOINT" --connect --host-label radar-host \
    --summary-out "$OUT/gateway-export$1.json"
  EXPORT_PID=$LAST_PID
}
start_export ""
wait_log "$EXPORT_PID" "$OUT/gateway-export.log" "export running" 30
start emulator "$NS_A" "$BIN/sensor-emulator" --run-id "$RUN_A" --scenario "$SCENARIO" --rate-hz "$RATE_HZ" \
  --duration "$DURATION" --noise paper --seed 1 --wait-for-subscribers 1 --summary-out "$OUT/emulator.json" --cpu 0
EMU_PID=$LAST_PID
T0=$(date +%s.%N)
elapsed() { awk -v t0="$T0" -v t="$(date +%s.%N)" 'BEGIN { printf "%.3f", t - t0 }'; }
sleep_until() { local dt; dt=$(awk -v t0="$T0" -v at="$1" -v t="$(date +%s.%N)" 'BEGIN { d = t0 + at - t; printf "%.3f", (d > 0 ? d : 0) }'); sleep "$dt"; }

FAULTS=()
if (( LINK_FAULT )); then
  sleep_until "$(awk -v d="$DURATION" 'BEGIN { print d / 4 }')"
  ip -n "$NS_A" link set "$VETH_A" down
  DOWN_AT=$(elapsed)
  sleep 1
  ip -n "$NS_A" link set "$VETH_A" up
  UP_AT=$(elapsed)
  log "link down from ${DOWN_AT} s to ${UP_AT} s"
  FAULTS+=("{\"kind\":\"link-down\",\"from_s\":$DOWN_AT,\"to_s\":$UP_AT}")
fi
if (( GW_RESTART )); then
  sleep_until "$(awk -v d="$DURATION" 'BEGIN { print d * 2 / 3 }')"
  kill -KILL "$EXPORT_PID"
  wait "$EXPORT_PID" 2>/dev/null || true
  KILL_AT=$(elapsed)
  sleep 0.3
  start_export "-2"
  RESTART_AT=$(elapsed)
  log "export gateway killed at ${KILL_AT} s, restarted at ${RESTART_AT} s"
  FAULTS+=("{\"kind\":\"export-gateway-kill\",\"from_s\":$KILL_AT,\"to_s\":$RESTART_AT}")
fi

# --- the end -------------------------------------------------------------------------------------
FAIL=()
# wait_pid PID SECONDS: sets RC to its exit code, or 124 after SECONDS (it is then left running).
wait_pid() {
  local pid="$1" n=$(( $2 * 20 ))
  RC=124
  while (( n-- > 0 )); do
    if ! kill -0 "$pid" 2>/dev/null; then
      RC=0; wait "$pid" || RC=$?; return
    fi
    sleep 0.05
  done
}
wait_pid "$EMU_PID" $(( ${DURATION%.*} + 40 ))
[[ $RC == 0 ]] || FAIL+=("sensor-emulator exited with $RC")
wait_pid "$MONITOR_PID" 40
# 4: the monitor's report is written but a radar sample lacks an estimate (judged below).
[[ $RC == 0 || $RC == 4 ]] || FAIL+=("monitor exited with $RC")
for pid in "${EST_PIDS[@]}" "$IMPORT_PID" "$EXPORT_PID"; do kill -TERM "$pid" 2>/dev/null || true; done
for i in "${!EST_PIDS[@]}"; do
  wait_pid "${EST_PIDS[$i]}" 10; [[ $RC == 0 ]] || FAIL+=("estimator ${EST_NAMES[$i]} exited with $RC")
done
wait_pid "$IMPORT_PID" 10; [[ $RC == 0 ]] || FAIL+=("import gateway exited with $RC")
wait_pid "$EXPORT_PID" 10; [[ $RC == 0 ]] || FAIL+=("export gateway exited with $RC")

FAULTS_JSON="[$(IFS=,; echo "${FAULTS[*]}")]"
FAIL_JSON="$(printf '%s\n' "${FAIL[@]}" | python3 -c 'import json,sys; print(json.dumps([l for l in sys.stdin.read().splitlines() if l]))')"
REPORT="$OUT/two-hosts.json"
python3 - "$OUT" "$REPORT" "$FAULTS_JSON" "$FAIL_JSON" "$RATE_HZ" "$MAX_AGE_MS" <<'PY'
import json, os, sys
out, report_path, faults, failures, rate_hz, max_age = sys.argv[1:7]
def load(name):
    p = os.path.join(out, name)
    try:
        with open(p) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None
mon = load("report.json") or {}
imp = load("gateway-import.json") or {}
exports = [e for e in (load("gateway-export.json"), load("gateway-export-2.json")) if e]
emu = load("emulator.json") or {}
radar_imp = (imp.get("services") or {}).get("radar") or {}
samples = emu.get("samples")
if samples is None:
    samples = (imp.get("emulator") or {}).get("samples")
forwarded = radar_imp.get("forwarded")
dropped = radar_imp.get("dropped_by_gateway")
accounting_ok = None not in (samples, forwarded, dropped) and forwarded + dropped == samples
local = imp.get("local_latency_us") or {}
ests = {}
explained = accounting_ok and bool(mon.get("estimators"))
for name, e in (mon.get("estimators") or {}).items():
    lat = e.get("latency_us") or {}
    ests[name] = {
        "estimates": e.get("estimates"),
        "missing": e.get("missing"),
        "duplicates": e.get("duplicates"),
        "deadline_misses": e.get("deadline_misses"),
        "latency_clock": e.get("latency_clock"),
        "latency_us": {k: lat.get(k) for k in ("p50", "p99", "max")},
        "local_latency_us": {k: (local.get(name) or {}).get(k) for k in ("p50", "p99", "max")},
        "cpu_percent": e.get("cpu_percent"),
    }
    lp50, llp50 = (imp.get("link_latency_us") or {}).get("p50"), (local.get(name) or {}).get("p50")
    ests[name]["link_over_local_p50"] = lp50 / llp50 if lp50 and llp50 else None
    if e.get("missing") != dropped or e.get("duplicates", 0) != 0:
        explained = False
def cpu(side):
    procs = (side or {}).get("cpu", {}).get("processes", {})
    cores = (side or {}).get("cpu", {}).get("cores", {})
    return {"processes": {k: {"cpu_percent": v.get("cpu_percent"), "max_rss_kib": v.get("max_rss_kib")}
                          for k, v in procs.items()},
            "cores_busy_percent": {k: v.get("busy_percent") for k, v in cores.items()}}
def gw_cpu(side, role):
    for k, v in ((side or {}).get("cpu", {}).get("processes", {})).items():
        if k.startswith(role):
            return v.get("cpu_percent")
    return None
radar_cpu = cpu(exports[0] if exports else None)
for e in exports[1:]:
    radar_cpu["processes"].update({k + " (restarted)": v for k, v in cpu(e)["processes"].items()})
link = imp.get("link_latency_us") or {}
rep = {
    "complete": bool(mon.get("complete")),
    "complete_except_gateway_gap": bool(explained) and not json.loads(failures),
    "radar_samples": samples,
    "forwarded": forwarded,
    "dropped_by_gateway": dropped,
    "accounting_ok": accounting_ok,
    "drops": {k: radar_imp.get(k) for k in ("export_side", "link_lost", "restart_gap", "head_gap",
              "tail_gap", "stale", "queue_full", "republish_failed", "unattributed")},
    "monitor_radar_received": (mon.get("radar") or {}).get("received"),
    "monitor_radar_gaps": (mon.get("slots") or {}).get("radar_gaps"),
    "rate_hz": float(rate_hz),
    "max_age_ms": float(max_age),
    "link_latency_us": {k: link.get(k) for k in ("count", "p50", "p99", "max")},
    "link_latency_all_us": imp.get("link_latency_all_us"),
    "estimators": ests,
    "gateways": {
        "import": {"forwarded": imp.get("forwarded"), "dropped_by_gateway": imp.get("dropped_by_gateway"),
                   "services": imp.get("services")},
        "export": [{"epoch": e.get("epoch"), "forwarded": e.get("forwarded"),
                    "dropped_by_gateway": e.get("dropped_by_gateway"), "services": e.get("services")}
                   for e in exports],
    },
    "gateway_cpu_percent": {"radar_host": [gw_cpu(e, "gateway/export") for e in exports],
                            "track_host": gw_cpu(imp, "gateway/import")},
    "cpu": {"radar_host": radar_cpu, "track_host": cpu(imp)},
    "faults": json.loads(faults),
    "failures": json.loads(failures),
}
tmp = report_path + ".partial"
with open(tmp, "w") as f:
    json.dump(rep, f, indent=1)
    f.write("\n")
os.replace(tmp, report_path)
def f(v, d=0):
    return "-" if v is None else f"{v:.{d}f}"
print(f"two hosts over zenoh: {samples} radar samples, forwarded {forwarded}, dropped_by_gateway {dropped} "
      f"({', '.join(f'{k} {v}' for k, v in rep['drops'].items() if v)}); accounting {'ok' if accounting_ok else 'MISMATCH'}")
print(f"link latency us (export -> import, realtime): p50 {f(link.get('p50'))} p99 {f(link.get('p99'))} max {f(link.get('max'))}")
for n, e in ests.items():
    print(f"  {n:14} estimates {e['estimates']} missing {e['missing']} deadline misses {e['deadline_misses']}; "
          f"radar publish -> estimate us ({e['latency_clock']}) p50 {f(e['latency_us']['p50'])} p99 {f(e['latency_us']['p99'])}; "
          f"local (republish -> estimate) p50 {f(e['local_latency_us']['p50'])} p99 {f(e['local_latency_us']['p99'])}; "
          f"link p50 / local p50 {f(e['link_over_local_p50'], 1)}")
g = rep["gateway_cpu_percent"]
print(f"gateway CPU % of a core: radar host {', '.join(f(v, 1) for v in g['radar_host'])}; track host {f(g['track_host'], 1)}")
print(f"complete: {rep['complete']}; complete except the explained gateway gap: {rep['complete_except_gateway_gap']}")
for x in rep["failures"]:
    print(f"FAILED: {x}")
PY
if [[ -n "$JSON" ]]; then cp "$REPORT" "$JSON.partial.$$" && mv "$JSON.partial.$$" "$JSON"; fi
OK=$(python3 -c 'import json,sys; print(1 if json.load(open(sys.argv[1]))["complete_except_gateway_gap"] else 0)' "$REPORT")
[[ $OK == 1 ]] || exit 1
