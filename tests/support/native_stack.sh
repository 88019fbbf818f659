# Sourced by the CLI tests that run against the native stack (tools/stack) on ports of their own and in a
# run folder of their own, so that a developer's stack is left alone:
#
#   root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
#   source "$root/tests/support/native_stack.sh" NAME PORT_OFFSET [SAMPLE_IFC]
#
# It sets bin (SITENAV_BIN_DIR, else build/bin), sample (the IFC file, by default the sample building) and
# run (a temporary folder), defines `fail MESSAGE` (prints "NAME: FAIL: MESSAGE" and the orchestrator's last
# log lines, exits 1), brings the stack up (down again and the run folder removed at exit) and takes its
# environment (the services' addresses).
native_stack_test=$1
bin=${SITENAV_BIN_DIR:-$root/build/bin}
sample=${3:-$root/sim/scenes/sample_building.ifc}
run=$(mktemp -d)
export SITENAV_BIN_DIR=$bin SITENAV_RUN_DIR=$run SITENAV_STACK_PORT_OFFSET=$2 SITENAV_STACK_WAIT_S=30
fail() { echo "$native_stack_test: FAIL: $*" >&2; "$root/tools/stack" logs orchestrator 2>/dev/null | tail -n 5 >&2 || true; exit 1; }
cleanup() { "$root/tools/stack" down >/dev/null 2>&1 || true; rm -rf "$run"; }
trap cleanup EXIT

"$root/tools/stack" up >/dev/null || fail "tools/stack up"
eval "$("$root/tools/stack" env)"
