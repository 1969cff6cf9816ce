# Shared by the bench scripts (sourced, not run).
# bench_ns CMD...: runs `shpb bench ... --json` and prints its ns per contact-step to 2 decimals; a
# command that fails, or prints no JSON with ns_per_contact_step, is named on stderr and returns 1.
bench_ns() {
  local out status=0
  out=$("$@") || status=$?
  if [ "$status" -ne 0 ]; then
    echo "bench_ns: '$*' exited with status $status" >&2
    return 1
  fi
  python3 -c '
import json, sys
try:
    print(round(float(json.loads(sys.stdin.read())["ns_per_contact_step"]), 2))
except (ValueError, KeyError, TypeError) as e:
    sys.exit("bench_ns: %s printed no JSON object with ns_per_contact_step (%s: %s)" % (sys.argv[1], type(e).__name__, e))
' "$*" <<< "$out"
}
# require_executables SCRIPT BINARY...: exits with status 2 naming the first BINARY that is not an
# executable file (a relative path is taken from the current folder).
require_executables() {
  local script=$1; shift
  local b
  for b in "$@"; do
    [ -f "$b" ] && [ -x "$b" ] || {
      echo "$script: '$b' is not an executable file (from $(pwd))" >&2
      exit 2
    }
  done
}
# build_core_latency OUT: compiles core_latency.cpp (the core-to-core round trip) to OUT.
build_core_latency() { g++ -O2 -pthread "$(dirname "${BASH_SOURCE[0]}")/core_latency.cpp" -o "$1"; }
