#!/usr/bin/env bash
# launch/gen-docs.sh: regenerates the shell completions (bash, zsh, fish) and man pages of every
# binary into docs/cli/ from their clap definitions (`BINARY --generate-docs DIR`).
#
#   launch/gen-docs.sh [--no-build]
#
# The man pages (NAME.1) are committed; the completions are not (.gitignore). tests/pipeline-tests/tests/cli_docs.rs
# fails while a committed man page differs from the generated one.
# Install: copy docs/cli/NAME.bash to /etc/bash_completion.d/, _NAME to a directory of $fpath,
# NAME.fish to ~/.config/fish/completions/, NAME.1 to /usr/local/share/man/man1/.
SCRIPT=gen-docs.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib/prelude.sh"
BINARIES=(estimator estimator-run tracker-run sensor-emulator monitor recorder recorder-export gateway
  pipeline-launch pipeline-tool soak)
BUILD=1
while [[ $# -gt 0 ]]; do
  case "$1" in
    --no-build) BUILD=0; shift ;;
    -h|--help) sed -n '2,10p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
done
BIN="${CARGO_TARGET_DIR:-$ROOT/target}/release"
if [[ $BUILD == 1 ]]; then
  LOG="$(mktemp)"
  cargo_build_workspace release "$LOG"
  rm -f "$LOG"
fi
need_binaries "$BIN" "${BINARIES[@]}"
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT
for b in "${BINARIES[@]}"; do
  "$BIN/$b" --generate-docs "$TMP" || { echo "$SCRIPT: $b --generate-docs failed" >&2; exit 1; }
done
mkdir -p "$ROOT/docs/cli"
cp "$TMP"/* "$ROOT/docs/cli/"
echo "$SCRIPT: $(ls "$ROOT/docs/cli" | wc -l) files in docs/cli"
