#!/usr/bin/env bash
# launch/run.sh: runs the whole real-time pipeline once and prints the monitor's summary.
#
#   launch/run.sh [--scenario S] [--estimators ycoo,luenberger] [--duration S] [--out DIR]
#                 [--run-id R] [--rate-hz HZ] [--noise paper|none | --noise-std SIGMA] [--seed N]
#                 [--csv FILE --init X,Y,V,PSI_RAD]
#                 [--wait waitset|spin|predictive] [--histogram FILE] [--dt S] [--cpu-emulator N] [--cpu-monitor N]
#                 [--cpu-estimators N] [--rt-priority P] [--profile release|debug] [--no-build]
#                 [--record FILE.mcap] [--foxglove [--foxglove-port 8765]] [--tui] [--check-only]
#                 [--no-tui] [--no-foxglove] [--pin]
#   launch/run.sh --scene S [--tracker-algo traffic-imm|ekf|imm|ycoo-robust] [--tracker-threads K]
#                 [--scene-rate-hz HZ] [--duration S] [--seed N] [--wait waitset|predictive] ...
#   launch/run.sh --config FILE.toml [any flag above: it overrides the file]
#
# Multi-target (--scene): the emulator publishes the scene's scans (built-in crossing, highway,
# scale-N, or a scenes-v1 file) at its radar rate, one tracker-run (--tracker-algo, default traffic-imm)
# tracks them, told the scene's radar; the monitor reports per scan GOSPA, id switches and the
# latency scan -> track list (report.json, scans.csv, summary.txt). --estimators is not used.
#
# After the argument checks (and the build) it execs target/PROFILE/pipeline-launch, the one
# launcher (launch/pipeline-ops/src/launcher.rs). Order of start (no lost first samples): stale resources
# of the run id are removed; the monitor starts (it subscribes to estimates before radar), then
# every estimator (estimate publisher before radar subscriber), then the emulator with
# --wait-for-subscribers = estimators + 1, so the first radar sample is published only when every
# estimator and the monitor are connected.
# The estimators start from the scenario's initial state (the paper's observers assume it known),
# or from --init. With --csv the emulator replays that measurement file (no truth, so no errors).
# The monitor ends by itself once every estimator has answered the last radar sample; the
# estimators are then stopped with SIGTERM (SIGKILL after 5 s) and the run's iceoryx2 resources
# removed, also on failure. An estimator entry is ALGO or NAME=ALGO. Output in
# out/pipeline/<run-id>/ (--out): report.json, samples.csv, summary.txt, emulator.json, and
# LABEL.log + LABEL.stdout per process (monitor, emulator, estimator-NAME).
#
# Recording (--record FILE.mcap) and the live view (--foxglove): the recorder (monitor/recorder)
# starts before the emulator as one more radar subscriber (the emulator waits for it; with --scene
# it records the scans, the truth scans and every tracker's track lists and counts as one more
# scan subscriber), pinned to the monitor's CPU, and ends by itself after the emulator's end; the MCAP file appears
# whole at the end and the summary says where it is. Its log is recorder.log.
#
# The dashboard (--tui; needs a terminal on stdout, else exit 2): the monitor runs `monitor --tui`
# on this terminal instead of logging to monitor.log/monitor.stdout (every other process still
# logs to its files; the launcher's own log lines go to launcher.log while the dashboard is up).
# When the run ends the dashboard closes and the monitor prints its summary on the terminal.
# `q` (or Ctrl-C) before the end stops the run: the monitor writes its report, the emulator and
# the estimators get SIGTERM, the run's iceoryx2 resources are removed, exit 1. In a pipeline
# file: `[monitor] tui = true`. launch/tui-demo.sh runs it in a detached tmux pane.
#
# --check-only: checks the arguments (as below) and exits 0 without building or starting
# anything (launch/tui-demo.sh checks its run.sh flags so before it starts tmux).
#
# One pipeline file (--config FILE.toml, examples in launch/pipelines/): the source, radar,
# estimators or trackers, scheduling, monitor and outputs of a run; keys and rules in
# launch/pipeline-ops/src/pipeline_file.rs. pipeline-launch checks the whole file before it creates or
# starts anything (an error is FILE:LINE:COLUMN: key: message, exit 2); every flag given here
# overrides the file, wherever it stands.
#
# Exit code: 0 when every process ended cleanly and the report is complete (every radar seq has an
# estimate from every estimator); 1 otherwise (also when stopped by Ctrl-C or q); 2 for bad
# arguments or a bad input file: pipeline-launch reads the scenario (or the CSV, or the scene,
# or the pipeline file) before it creates the out directory or starts anything, and names the
# file, line and field of the error.
#
# Arguments (checked before anything is created, built or started; a bad one exits 2):
#   --scenario     a built-in name (lane_change, ...) or FILE or FILE#NAME (FILE must exist)
#   --estimators   1-16 comma-separated ALGO or NAME=ALGO; ALGO one of ycoo, ycoo-robust,
#                  luenberger, ekf, imm; NAME 1-31 bytes of [A-Za-z0-9_.-] (no '..'), unique
#   --duration     seconds, > 0 and <= 86400 (default: the scenario's duration)
#   --run-id       1-32 characters of [A-Za-z0-9_-] (default run-DATE-TIME-PID)
#   --rate-hz      radar rate, 1..10000 Hz          --dt  estimator step, 1e-6..1e-2 s
#   --noise-std    per-sample sigma, 0..100 m       --seed  integer 0..2^63-1
#   --csv          an existing file; needs --init X,Y,V,PSI_RAD (four numbers)
#   --cpu-*        a CPU index 0..(nproc - 1) (defaults: emulator and monitor 0, estimators 1)
#   --rt-priority  SCHED_FIFO priority 1..99 (needs root, CAP_SYS_NICE or an rtprio limit)
#   --out          a directory (created; must not be an existing file)
#   --wait         how the estimators wait: waitset (default), spin (a core each), predictive
#                  (sleep to a learned margin before the next sample, poll, fall back to the WaitSet)
#   --scene        crossing, highway, scale-N (N = 100..10000; 1..100000 with --scene-rate-hz)
#                  or an existing scenes-v1 FILE
#   --tracker-algo traffic-imm (default), ekf, imm or ycoo-robust   --tracker-threads 1..256 (default 1)
#   --scene-rate-hz the scene's radar rate instead of its own, 0.001..1000 Hz
#   --histogram    the monitor's latency histogram FILE (+ one .hgrm per estimator); its directory
#                  must exist
#   --record       the MCAP FILE to write; its directory must exist, it is not a directory
#   --foxglove     serve the run live on ws://127.0.0.1:PORT    --foxglove-port PORT  1..65535
#   --tui          the monitor's dashboard on this terminal (stdout must be a terminal)
#   --no-tui, --no-foxglove  undo an earlier --tui / --foxglove, e.g. a pipeline file's
#                  `tui = true` / `foxglove = true` (the last one given wins; a port is then
#                  ignored)
#   --pin          pin as the --cpu-* flags say (undoes a pipeline file's `pin = false`)
#   --config       an existing pipeline FILE.toml
SCRIPT=run.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib/prelude.sh"
SCENARIO=lane_change
ESTIMATORS=ycoo,luenberger
DURATION=""
OUT=""
RUN_ID="run-$(date +%Y%m%d-%H%M%S)-$$"
RATE_HZ=1000
NOISE=(--noise paper)
SEED=1
WAIT=waitset
DT=1e-4
CPU_EMU=0
CPU_MON=0
CPU_EST=$(cpu_default 1)
RT_PRIO=""
PROFILE=release
BUILD=1
CSV=""
INIT=""
HISTOGRAM=""
SCENE=""
TRACKER_ALGO=traffic-imm
TRACKER_THREADS=1
SCENE_RATE=""
RECORD=""
FOXGLOVE=0
NO_FOXGLOVE=0
FOX_PORT=""
TUI=0
CHECK_ONLY=0
CONFIG=""
# The flags as given (for pipeline-launch after --config, so that they override the file).
GIVEN=()

while [[ $# -gt 0 ]]; do
  case "$1" in
    --no-build) BUILD=0; shift; continue ;;
    --foxglove) FOXGLOVE=1; GIVEN+=(--foxglove); shift; continue ;;
    --tui) TUI=1; GIVEN+=(--tui); shift; continue ;;
    --no-foxglove) FOXGLOVE=0; NO_FOXGLOVE=1; GIVEN+=(--no-foxglove); shift; continue ;;
    --no-tui) TUI=0; GIVEN+=(--no-tui); shift; continue ;;
    --pin) GIVEN+=(--pin); shift; continue ;;
    --check-only) CHECK_ONLY=1; shift; continue ;;
    -h|--help) usage_from_header; exit 0 ;;
    --*) ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
  case "$1" in
    --scenario|--estimators|--duration|--out|--run-id|--rate-hz|--noise|--noise-std|--seed|--wait|\
    --dt|--cpu-emulator|--cpu-monitor|--cpu-estimators|--rt-priority|--profile|--csv|--init|--histogram|\
    --scene|--tracker-algo|--tracker-threads|--scene-rate-hz|--record|--foxglove-port|--config)
      need_value "$@" ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
  case "$1" in
    --scenario) check_scenario "$1" "$2"; SCENARIO="$2" ;;
    --estimators) check_estimators "$1" "$2"; ESTIMATORS="$2" ;;
    --duration) check_number "$1" "$2" '>0' 86400; DURATION="$2" ;;
    --out) check_out_dir "$1" "$2"; OUT="$2" ;;
    --run-id) check_run_id "$1" "$2"; RUN_ID="$2" ;;
    --rate-hz) check_number "$1" "$2" 1 10000; RATE_HZ="$2" ;;
    --noise) check_choice "$1" "$2" 'paper|none'; NOISE=(--noise "$2") ;;
    --noise-std) check_number "$1" "$2" 0 100; NOISE=(--noise-std "$2") ;;
    --seed) check_seed "$1" "$2"; SEED="$2" ;;
    --wait) check_choice "$1" "$2" 'waitset|spin|predictive'; WAIT="$2" ;;
    --histogram) check_output_file "$1" "$2"; HISTOGRAM="$2" ;;
    --dt) check_number "$1" "$2" 1e-6 1e-2; DT="$2" ;;
    --cpu-emulator) check_cpu "$1" "$2"; CPU_EMU="$2" ;;
    --cpu-monitor) check_cpu "$1" "$2"; CPU_MON="$2" ;;
    --cpu-estimators) check_cpu "$1" "$2"; CPU_EST="$2" ;;
    --rt-priority) check_rt_priority "$1" "$2"; RT_PRIO="$2" ;;
    --profile) check_choice "$1" "$2" 'release|debug'; PROFILE="$2" ;;
    --csv) check_input_file "$1" "$2"; CSV="$2" ;;
    --init) check_init "$1" "$2"; INIT="$2" ;;
    --scene)
      if [[ ! "$2" =~ ^(crossing|highway|scale-[0-9]+)$ ]]; then check_input_file "$1" "$2"; fi
      SCENE="$2" ;;
    --tracker-algo) check_choice "$1" "$2" 'traffic-imm|ekf|imm|ycoo-robust'; TRACKER_ALGO="$2" ;;
    --tracker-threads) check_int "$1" "$2" 1 256; TRACKER_THREADS="$2" ;;
    --scene-rate-hz) check_number "$1" "$2" 0.001 1000; SCENE_RATE="$2" ;;
    --record) check_output_file "$1" "$2"; RECORD="$2" ;;
    --foxglove-port) check_int "$1" "$2" 1 65535; FOX_PORT="$2" ;;
    --config) check_input_file "$1" "$2"; CONFIG="$2" ;;
  esac
  case "$1" in
    --profile|--config) ;;
    --tracker-algo) GIVEN+=(--trackers "$2") ;;
    *) GIVEN+=("$1" "$2") ;;
  esac
  shift 2
done
check_estimators --estimators "$ESTIMATORS"   # the default too
if [[ -z "$CONFIG" ]]; then   # with a file, pipeline-launch checks the flags and the file together
  [[ -z "$CSV" || -n "$INIT" ]] || die "--csv needs --init X,Y,V,PSI_RAD (a CSV has no initial state)"
  [[ -z "$SCENE" || -z "$CSV" ]] || die "--scene and --csv exclude each other"
  [[ -z "$SCENE" || "$WAIT" != spin ]] || die "--wait spin is not available with --scene (waitset or predictive)"
  [[ -n "$SCENE" || -z "$SCENE_RATE" ]] || die "--scene-rate-hz needs --scene"
  # The scale-N range of traffic::builtin: N = 100..10000 at the scene's own 10 Hz; generated at
  # --scene-rate-hz (traffic::builtin::scale_scene), N = 1..100000.
  if [[ "$SCENE" =~ ^scale-([0-9]+)$ ]]; then
    if [[ -n "$SCENE_RATE" ]]; then check_int "--scene scale-N: N" "${BASH_REMATCH[1]}" 1 100000
    else check_int "--scene scale-N (without --scene-rate-hz): N" "${BASH_REMATCH[1]}" 100 10000; fi
  fi
  [[ -z "$FOX_PORT" || $FOXGLOVE == 1 || $NO_FOXGLOVE == 1 ]] || die "--foxglove-port needs --foxglove"
fi
[[ $CHECK_ONLY == 0 ]] || exit 0
# The dashboard draws on stdout (pipeline-launch checks it too, also for a file's `tui = true`).
[[ $TUI == 0 || -t 1 ]] \
  || die "--tui needs a terminal on stdout (the monitor's dashboard draws there); run without --tui to log the monitor to files"

TARGET_DIR="${CARGO_TARGET_DIR:-$ROOT/target}"
BIN="$TARGET_DIR/$PROFILE"
BINARIES=(estimator-run tracker-run sensor-emulator monitor pipeline-tool pipeline-launch)
if [[ -n "$RECORD" || $FOXGLOVE == 1 || -n "$CONFIG" ]]; then
  BINARIES+=(recorder)
fi
[[ $BUILD == 1 ]] || need_binaries "$BIN" "${BINARIES[@]}"
DEFAULT_OUT="$ROOT/out/pipeline/$RUN_ID"
# A bad input file (pipeline file, scenario, CSV, scene) must leave no out directory behind:
# pipeline-launch reads them, then creates the directory; the build log goes to a temporary file
# (kept, and its path printed, when the build fails).
if [[ $BUILD == 1 ]]; then
  BUILD_LOG="$(mktemp "${TMPDIR:-/tmp}/run-sh-build.XXXXXX")"
  cargo_build_workspace "$PROFILE" "$BUILD_LOG"
  rm -f "$BUILD_LOG"
  need_binaries "$BIN" "${BINARIES[@]}"
fi
if [[ -n "$CONFIG" ]]; then
  # The file may name the out directory.
  exec "$BIN/pipeline-launch" --run-id "$RUN_ID" --out "$DEFAULT_OUT" --bin-dir "$BIN" \
    --config "$CONFIG" "${GIVEN[@]}"
fi
OUT="${OUT:-$DEFAULT_OUT}"

# The launcher (pipeline-ops' pipeline-launch) does the rest: the start and stop order of the
# header, the logs, the summary on stdout, the clean-up of the run's iceoryx2 resources (also on
# failure or Ctrl-C), and the exit code.
RT=(); [[ -n "$RT_PRIO" ]] && RT=(--rt-priority "$RT_PRIO")
DUR=(); [[ -n "$DURATION" ]] && DUR=(--duration "$DURATION")
FEED=(); [[ -n "$CSV" ]] && FEED=(--csv "$CSV")
START=(); [[ -n "$INIT" ]] && START=(--init "$INIT")
HIST=(); [[ -n "$HISTOGRAM" ]] && HIST=(--histogram "$HISTOGRAM")
REC=(); [[ -n "$RECORD" ]] && REC=(--record "$RECORD")
[[ $FOXGLOVE == 1 ]] && REC+=(--foxglove)
[[ -n "$FOX_PORT" && $FOXGLOVE == 1 ]] && REC+=(--foxglove-port "$FOX_PORT")
DASH=(); [[ $TUI == 1 ]] && DASH=(--tui)
MULTI=()
if [[ -n "$SCENE" ]]; then
  MULTI=(--scene "$SCENE" --trackers "$TRACKER_ALGO" --tracker-threads "$TRACKER_THREADS")
  [[ -n "$SCENE_RATE" ]] && MULTI+=(--scene-rate-hz "$SCENE_RATE")
fi
exec "$BIN/pipeline-launch" --run-id "$RUN_ID" --out "$OUT" --bin-dir "$BIN" \
  --scenario "$SCENARIO" --estimators "$ESTIMATORS" "${DUR[@]}" --rate-hz "$RATE_HZ" \
  "${NOISE[@]}" --seed "$SEED" --wait "$WAIT" --dt "$DT" "${FEED[@]}" "${START[@]}" "${HIST[@]}" "${MULTI[@]}" \
  --cpu-emulator "$CPU_EMU" --cpu-monitor "$CPU_MON" --cpu-estimators "$CPU_EST" "${RT[@]}" "${REC[@]}" \
  "${DASH[@]}"
