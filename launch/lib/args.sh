# launch/lib/args.sh: argument checks shared by every script of launch/ and bench/peers/.
#
# Source it after setting SCRIPT (the name printed in messages; default: the caller's file name):
#
#   SCRIPT=run.sh; source "$ROOT/launch/lib/args.sh"
#
# Every check prints "SCRIPT: message" on stderr and exits 2 on failure (die), so a script calls
# them all before it creates a directory, starts a build or starts a process. These are generic
# checks of a script's own values (numbers, names, paths). What the Rust binaries own (algorithm
# and tracker names, wait modes, scenario and scene names, the estimators of a run) is not listed
# here: a script passes such a value on and lets the binary check it before anything starts
# (`pipeline-launch --check-only` through check_with, or the binary's own exit 2). The rules:
#
#   need_value FLAG [VALUE...]      FLAG must be followed by a value: not missing, not empty, not
#                                   another option ("--x"). Call it as `need_value "$@"` in the
#                                   option loop, where $1 is the flag.
#   check_number FLAG VALUE MIN MAX a decimal number (123, -1.5, .5, 1e-4; no NaN, inf, hex or
#                                   trailing garbage) with MIN <= VALUE <= MAX; MIN written ">0"
#                                   means VALUE > 0 (exclusive).
#   check_int FLAG VALUE MIN MAX    a decimal integer (optional '-', digits only) in [MIN, MAX];
#                                   exact for any length (compared as strings, no 64-bit wrap).
#   check_name FLAG VALUE [MAX]     1..MAX bytes (default 31: the wire's char[32] with its NUL) of
#                                   [A-Za-z0-9_.-], not "." or "..", no ".." inside: safe as a file
#                                   name, a node name and a wire name.
#   check_run_id FLAG VALUE         check_name with the run id's length, RUN_ID_MAX (32), and no
#                                   '.' (wire RunId accepts 1-32 of [A-Za-z0-9_-]; every
#                                   binary refuses anything else, so the script refuses it first).
#   check_choice FLAG VALUE 'a|b|c' VALUE is one of the alternatives (a script's own choices).
#   check_number_list FLAG VALUE MIN MAX    a comma list of numbers, each as check_number.
#   split_estimators VALUE          splits a comma list of ALGO or NAME=ALGO into EST_NAMES and
#                                   EST_ALGOS (unchecked: pipeline-launch --check-only checks it).
#   check_with PROGRAM ARGS...      runs a binary's check (e.g. pipeline-launch --check-only ...,
#                                   its output on stderr); when it refuses, says so and exits
#                                   with its code (2 for bad arguments).
#   check_cpu FLAG VALUE            an integer 0..(nproc - 1); cpu_default WANT gives WANT or,
#                                   on a smaller machine, the highest index.
#   usage_from_header [FILE]        prints the leading comment block of FILE ($0): --help.
#   check_rt_priority FLAG VALUE    an integer 1..99 (SCHED_FIFO).
#   check_seed FLAG VALUE           an integer 0..9223372036854775807.
#   check_output_file FLAG VALUE    its directory exists and it is not a directory itself.
#   check_out_dir FLAG VALUE        not an existing non-directory.
#   check_inject FLAG VALUE         the emulator's fault schedule: KIND@T or silence@T0-T1, comma
#                                   separated, T in 0..86400 s, T0 <= T1.
#
# Only bash, awk and coreutils are used.

SCRIPT="${SCRIPT:-$(basename "${BASH_SOURCE[1]:-$0}")}"

# wire: run ids of 1-32 characters.
RUN_ID_MAX=32
# Estimator names travel as char[32] including the terminating NUL.
NAME_MAX=31

die() { echo "$SCRIPT: $*" >&2; exit 2; }

# Prints the script's leading comment block (after the #! line) without the "# ": its --help.
usage_from_header() {
  awk 'NR == 1 { next } !/^#/ { exit } { sub(/^# ?/, ""); print }' "${1:-$0}"
}

# The highest CPU index, and a default CPU: WANT if this machine has it, else the highest.
cpu_max() { echo $(( $(nproc 2>/dev/null || echo 1) - 1 )); }
cpu_default() { local m; m="$(cpu_max)"; (( $1 <= m )) && echo "$1" || echo "$m"; }

need_value() {
  local flag="$1"
  [[ $# -ge 2 ]] || die "$flag needs a value"
  [[ -n "$2" ]] || die "$flag needs a non-empty value"
  [[ "$2" != --* ]] || die "$flag needs a value (got the option '$2')"
}

# True when $1 is a plain decimal number (no NaN, inf, hex, spaces or trailing garbage).
_is_decimal() {
  [[ "$1" =~ ^[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?$ ]]
}

check_number() {
  local flag="$1" value="$2" min="$3" max="$4" excl=0
  if [[ "$min" == ">"* ]]; then excl=1; min="${min#>}"; fi
  _is_decimal "$value" || die "$flag '$value' is not a number"
  local lo="[$min"; [[ $excl == 1 ]] && lo="($min"
  awk -v v="$value" -v lo="$min" -v hi="$max" -v ex="$excl" 'BEGIN {
      v += 0; lo += 0; hi += 0
      if (v != v) exit 1                       # NaN (cannot pass the regex, but be sure)
      if (ex == 1 ? !(v > lo) : !(v >= lo)) exit 1
      if (!(v <= hi)) exit 1                   # also rejects overflow to inf
      exit 0 }' || die "$flag $value is out of range $lo, $max]"
}

# Compares two decimal integers given as strings; prints -1, 0 or 1.
_int_cmp() {
  local a="$1" b="$2" sa=1 sb=1 LC_ALL=C
  [[ "$a" == -* ]] && { sa=-1; a="${a#-}"; }
  [[ "$b" == -* ]] && { sb=-1; b="${b#-}"; }
  a="${a#+}"; b="${b#+}"
  a="${a#"${a%%[!0]*}"}"; b="${b#"${b%%[!0]*}"}"   # strip leading zeros
  [[ -z "$a" ]] && { a=0; sa=1; }
  [[ -z "$b" ]] && { b=0; sb=1; }
  if [[ $sa != "$sb" ]]; then echo "$sa"; return; fi
  local c=0
  if (( ${#a} != ${#b} )); then
    (( ${#a} > ${#b} )) && c=1 || c=-1
  elif [[ "$a" != "$b" ]]; then
    # Equal-length digit strings in the C locale: the string order is the numeric order.
    # shellcheck disable=SC2071
    if [[ "$a" > "$b" ]]; then c=1; else c=-1; fi
  fi
  echo $(( c * sa ))
}

check_int() {
  local flag="$1" value="$2" min="$3" max="$4"
  [[ "$value" =~ ^-?[0-9]+$ && ! "$value" =~ ^-0+$ ]] || die "$flag '$value' is not an integer"
  local lo hi; lo="$(_int_cmp "$value" "$min")"; hi="$(_int_cmp "$value" "$max")"
  [[ $lo != -1 && $hi != 1 ]] || die "$flag $value is out of range [$min, $max]"
}

check_name() {
  local flag="$1" value="$2" max="${3:-$NAME_MAX}"
  local LC_ALL=C   # byte lengths, ASCII ranges
  [[ -n "$value" ]] || die "$flag: a name must not be empty"
  [[ "$value" =~ ^[A-Za-z0-9_.-]+$ ]] \
    || die "$flag '${value:0:80}': a name may contain only letters, digits, '_', '.' and '-'"
  (( ${#value} <= max )) \
    || die "$flag '${value:0:40}...': a name has at most $max bytes (got ${#value})"
  [[ "$value" != "." && "$value" != ".." && "$value" != *..* ]] \
    || die "$flag '$value': a name must not be '.' or '..' or contain '..'"
}

check_run_id() {
  local flag="$1" value="$2"
  check_name "$flag" "$value" "$RUN_ID_MAX"
  [[ "$value" != *.* ]] || die "$flag '$value': a run id may contain only letters, digits, '_' and '-'"
}

check_choice() {
  local flag="$1" value="$2" choices="$3" c
  local IFS='|'
  for c in $choices; do [[ "$value" == "$c" ]] && return 0; done
  die "$flag '$value' must be one of: ${choices//|/, }"
}

# Splits a comma list into the array _ITEMS, refusing empty items (",a", "a,", "a,,b").
_split_list() {
  local flag="$1" value="$2"
  [[ -n "$value" ]] || die "$flag needs at least one entry"
  [[ "$value" != ,* && "$value" != *, && "$value" != *,,* ]] \
    || die "$flag '$value' has an empty entry"
  IFS=',' read -r -a _ITEMS <<< "$value"
}

split_estimators() {
  local e
  IFS=',' read -r -a _ITEMS <<< "$1"
  EST_NAMES=(); EST_ALGOS=()
  for e in "${_ITEMS[@]}"; do
    if [[ "$e" == *=* ]]; then EST_NAMES+=("${e%%=*}"); EST_ALGOS+=("${e#*=}")
    else EST_NAMES+=("$e"); EST_ALGOS+=("$e"); fi
  done
}

check_with() {
  local rc=0 who="$1"
  [[ $who != bash || $# -lt 2 ]] || who="$2"
  "$@" >&2 || rc=$?
  (( rc == 0 )) || { echo "$SCRIPT: $(basename "$who") refused the arguments (its message above)" >&2; exit "$rc"; }
}

check_number_list() {
  local flag="$1" value="$2" min="$3" max="$4" e
  _split_list "$flag" "$value"
  for e in "${_ITEMS[@]}"; do check_number "$flag" "$e" "$min" "$max"; done
}

check_cpu() { check_int "$1" "$2" 0 "$(cpu_max)"; }

check_rt_priority() { check_int "$1" "$2" 1 99; }

check_seed() { check_int "$1" "$2" 0 9223372036854775807; }

check_output_file() {
  local flag="$1" value="$2" dir
  [[ ! -d "$value" ]] || die "$flag '$value' is a directory"
  dir="$(dirname -- "$value")"
  [[ -d "$dir" ]] || die "$flag '$value': directory '$dir' does not exist"
}

check_out_dir() {
  local flag="$1" value="$2"
  [[ ! -e "$value" || -d "$value" ]] || die "$flag '$value' exists and is not a directory"
}

check_inject() {
  local flag="$1" value="$2" item kind at a b
  _split_list "$flag" "$value"
  for item in "${_ITEMS[@]}"; do
    [[ "$item" == *@* ]] || die "$flag '$item': expected KIND@T or silence@T0-T1"
    kind="${item%%@*}"; at="${item#*@}"
    case "$kind" in
      nan|inf|outlier|dup|reorder|backwards) check_number "$flag" "$at" 0 86400 ;;
      silence)
        [[ "$at" == *-* ]] || die "$flag '$item': silence needs T0-T1"
        a="${at%%-*}"; b="${at#*-}"
        check_number "$flag" "$a" 0 86400; check_number "$flag" "$b" 0 86400
        awk -v a="$a" -v b="$b" 'BEGIN { exit !(b + 0 >= a + 0) }' \
          || die "$flag '$item': silence ends before it starts" ;;
      *) die "$flag '$item': unknown kind '$kind' (nan, inf, outlier, dup, reorder, backwards, silence)" ;;
    esac
  done
}
