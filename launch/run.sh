#!/usr/bin/env bash
# launch/run.sh: runs the whole real-time pipeline once and prints the monitor's summary.
#
#   launch/run.sh [--profile release|debug] [--no-build] [pipeline-launch flags ...]
#   launch/run.sh --scenario lane_change --estimators ycoo,luenberger --duration 10
#   launch/run.sh --scene highway --tracker-algo imm      # multi-target
#   launch/run.sh --config FILE.toml [flags: they override the file]
#   launch/run.sh --check-only [flags]                    # check them, start nothing, exit 0
#
# It builds the workspace (cargo build --workspace --bins --tests --locked; --profile debug
# without --release; --no-build skips it; the build log is a temporary file, kept and named when
# the build fails), then execs target/PROFILE/pipeline-launch (CARGO_TARGET_DIR is honoured) with
# the binaries' directory, a default run id (run-DATE-TIME-PID) and out directory
# (out/pipeline/<run-id>) and every other argument as given. pipeline-launch
# (launch/pipeline-ops) checks every flag and input file before it creates or starts anything: a
# bad one exits 2 with a message naming it, and nothing is written. Its flags (launch/run.sh
# --help lists them after this header): the scenario or --csv FILE --init X,Y,V,PSI_RAD, or a
# --scene (a built-in scene or a scenes-v1 file) for the multi-target tracker; the
# estimators (ALGO or NAME=ALGO) or --trackers (--tracker-algo); radar rate, noise, seed; how
# the estimators wait; CPUs and --rt-priority; --histogram, --record FILE.mcap (or a ROS 2 bag
# directory with --record-format rosbag2), --foxglove;
# --tui, the monitor's dashboard on this terminal; --config FILE.toml, a whole run in one file
# (launch/pipelines/).
#
# The run (launch/pipeline-ops/src/launcher.rs): stale resources of the run id are removed; the
# monitor starts (it subscribes to estimates before radar), then every estimator (estimate
# publisher before radar subscriber), then the emulator, which publishes its first sample only
# when every estimator and the monitor are connected. The estimators start from the scenario's
# initial state, or from --init; with --csv the emulator replays that file. The monitor ends by
# itself once every estimator has answered the last radar sample; the estimators are then
# stopped with SIGTERM (SIGKILL after 5 s) and the run's iceoryx2 resources removed, also on
# failure or Ctrl-C. Output in out/pipeline/<run-id>/ (--out): report.json, samples.csv,
# summary.txt, emulator.json, and LABEL.log + LABEL.stdout per process; with --record also
# plot.png, the recording drawn (as recorder-export plot draws it).
#
# Exit code: 0 when every process ended cleanly and the report is complete (every radar seq has an
# estimate from every estimator); 1 otherwise (also a failed build, and a run stopped by Ctrl-C
# or by q on the dashboard); 2 for bad arguments or a bad input file.
SCRIPT=run.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib/prelude.sh"
PROFILE=release
BUILD=1
HELP=0
RUN_ID="run-$(date +%Y%m%d-%H%M%S)-$$"
# Every argument but this script's own goes to pipeline-launch as given; the last --run-id names
# the default out directory.
PASS=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --no-build) BUILD=0; shift ;;
    --profile)
      need_value "$@"
      check_choice "$1" "$2" 'release|debug'; PROFILE="$2"; shift 2 ;;
    -h|--help) HELP=1; shift ;;
    --) PASS+=("$@"); break ;;
    *)
      [[ $1 == --run-id && $# -ge 2 ]] && RUN_ID="$2"
      [[ $1 == --run-id=* ]] && RUN_ID="${1#--run-id=}"
      PASS+=("$1"); shift ;;
  esac
done

BIN="${CARGO_TARGET_DIR:-$ROOT/target}/$PROFILE"
if [[ $HELP == 1 ]]; then
  usage_from_header
  if [[ -x "$BIN/pipeline-launch" ]]; then
    echo
    echo "The flags (after this script's --profile and --no-build), from $BIN/pipeline-launch --help:"
    echo
    exec "$BIN/pipeline-launch" --help
  fi
  echo
  echo "The flags are pipeline-launch's: build it (launch/run.sh --check-only builds), then"
  echo "launch/run.sh --help lists them."
  exit 0
fi

BINARIES=(estimator-run tracker-run sensor-emulator monitor pipeline-tool pipeline-launch)
if [[ $BUILD == 1 ]]; then
  BUILD_LOG="$(mktemp "${TMPDIR:-/tmp}/run-sh-build.XXXXXX")"
  cargo_build_workspace "$PROFILE" "$BUILD_LOG"
  rm -f "$BUILD_LOG"
fi
need_binaries "$BIN" "${BINARIES[@]}"
# Flags given after these defaults override them (pipeline-launch: the last occurrence wins; a
# --config file stands where it is given, so its out_dir overrides the default too).
exec "$BIN/pipeline-launch" --run-id "$RUN_ID" --out "$ROOT/out/pipeline/$RUN_ID" --bin-dir "$BIN" \
  "${PASS[@]}"
