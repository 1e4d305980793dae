# launch/lib/prelude.sh: the first lines of every script of launch/ and bench/peers/.
#
#   SCRIPT=run.sh
#   source "$(dirname "${BASH_SOURCE[0]}")/lib/prelude.sh"     # from bench/peers: ../../launch/lib
#
# Turns on strict mode (errexit, nounset, pipefail), sets ROOT to the repository's top folder and
# sources the argument checks (args.sh) and the build helper (build.sh).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
source "$ROOT/launch/lib/args.sh"
source "$ROOT/launch/lib/build.sh"
