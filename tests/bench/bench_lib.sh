# Shared by the bench scripts (sourced, not run).
# bench_ns CMD...: runs `shpb bench ... --json` and prints its ns per contact-step to 2 decimals.
bench_ns() { "$@" | python3 -c 'import json,sys; print(round(json.load(sys.stdin)["ns_per_contact_step"], 2))'; }
# build_core_latency OUT: compiles core_latency.cpp (the core-to-core round trip) to OUT.
build_core_latency() { g++ -O2 -pthread "$(dirname "${BASH_SOURCE[0]}")/core_latency.cpp" -o "$1"; }
