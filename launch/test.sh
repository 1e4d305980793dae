#!/usr/bin/env bash
# launch/test.sh: the project's test command (README): every crate's unit and integration tests,
# in release mode (the lab's and the pipeline's tests run real-time-sized workloads), on all cores.
#
#   launch/test.sh [CARGO TEST ARGUMENTS...]     e.g. launch/test.sh -p pipeline-tests --test run_sh
#
# Runs `cargo test --workspace --release --locked ARGS`. The arguments go to cargo unchanged (cargo
# checks them); this script only refuses an empty argument, which cargo would misread, with exit
# code 2. Needs cargo (Rust 1.89 or later, docs/requirements.md), bash and coreutils.
SCRIPT=test.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib/prelude.sh"
seen_dashdash=0
for a in "$@"; do
  case "$a" in
    --) seen_dashdash=1 ;;
    -h|--help) [[ $seen_dashdash == 1 ]] || { usage_from_header; exit 0; } ;;
    "") die "an argument is empty (quote the test filter or drop it)" ;;
  esac
done
command -v cargo >/dev/null || { echo "$SCRIPT: cargo not found (docs/requirements.md)" >&2; exit 1; }
cd "$ROOT"
cargo test --workspace --release --locked "$@"
