# launch/lib/build.sh: the one way the launch scripts build the pipeline binaries.
#
#   cargo_build PROFILE LOG [CARGO BUILD ARGS ...]
#   cargo_build_workspace PROFILE LOG [CARGO BUILD ARGS ...]
#
# cargo_build runs `cargo build [--release] ARGS` in $ROOT. cargo_build_workspace is what the
# scripts use: every binary and test target of the workspace (`--workspace --bins --tests
# --locked`, the build of the tests' helper in tests/pipeline-tests/src/lib.rs). cargo resolves features over
# what it is asked to build, so a `-p` subset resolves some dependencies (zerocopy, rand, zenoh)
# apart from `launch/test.sh`'s build and recompiles them, and each build then undoes the other;
# building what the workspace builds is a no-op after `launch/test.sh` and the other way round.
#
# Everything cargo prints goes to LOG; on a terminal one status line shows cargo's current step
# ("Compiling estimator-core ..."), otherwise every line is copied to stderr. On failure it
# prints the end of LOG and exits 1 (a build failure is not a bad argument). Needs ROOT and
# SCRIPT set (launch/lib/args.sh sets SCRIPT).

_build_progress() {
  local line width
  if [[ -t 2 ]]; then
    width=$(( ${COLUMNS:-80} - 3 )); (( width > 20 )) || width=77
    while IFS= read -r line; do
      line="${line#"${line%%[![:space:]]*}"}"
      printf '\r\033[K  %s' "${line:0:$width}" >&2
    done
    printf '\r\033[K' >&2
  else
    while IFS= read -r line; do printf '  %s\n' "$line" >&2; done
  fi
}

cargo_build() {
  local profile="$1" log="$2"; shift 2
  local flag=(); [[ $profile == release ]] && flag=(--release)
  echo "$SCRIPT: building $profile binaries (the first build takes a few minutes; log: $log)" >&2
  if ! (cd "$ROOT" && cargo build "${flag[@]}" "$@") 2>&1 | tee "$log" | _build_progress; then
    echo "$SCRIPT: build failed (full log: $log):" >&2
    tail -30 "$log" | sed 's/^/  /' >&2
    exit 1
  fi
}

cargo_build_workspace() {
  local profile="$1" log="$2"; shift 2
  cargo_build "$profile" "$log" --workspace --bins --tests --locked "$@"
}

# need_binaries DIR NAME...: every NAME is an executable in DIR, or exit 1 saying how to get it.
need_binaries() {
  local dir="$1" b; shift
  for b in "$@"; do
    [[ -x "$dir/$b" ]] || { echo "$SCRIPT: $dir/$b is missing (build it or drop --no-build)" >&2; exit 1; }
  done
}
