#!/usr/bin/env bash
# tests/contract/run against a live native stack: tools/stack up on ports offset by 15000 (gRPC
# 65050-65056, above Linux's ephemeral range; metrics 24100-24106) in its own run folder, then the suite
# with a HOST:+OFFSET target, with an explicit NAME=HOST:PORT list (metrics from GetServerInfo), and a
# bad target that must be refused. Usage: run_test.sh BUILD_DIR
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
build=${1:?usage: run_test.sh BUILD_DIR}
run=$(mktemp -d)
export SITENAV_BIN_DIR=${SITENAV_BIN_DIR:-$build/bin} SITENAV_RUN_DIR=$run SITENAV_STACK_PORT_OFFSET=15000 \
  SITENAV_STACK_WAIT_S=30
fail() { echo "contract_run_test: FAIL: $*" >&2; exit 1; }
cleanup() { "$root/tools/stack" down >/dev/null 2>&1 || true; rm -rf "$run"; }
trap cleanup EXIT

"$root/tools/stack" up >/dev/null || fail "tools/stack up"

"$root/tests/contract/run" --build-dir "$build" --target 127.0.0.1:+15000 >"$run/all.txt" 2>&1 ||
  { cat "$run/all.txt"; fail "the suite against all seven services"; }
grep -E '^\[  (PASSED|SKIPPED|FAILED) ' "$run/all.txt"
for name in orchestrator bim planner mapping vlm trigger sim; do
  [ "$(grep -c "^\[       OK \] .*/$name " "$run/all.txt")" -ge 5 ] || { cat "$run/all.txt"; fail "fewer than 5 tests passed for $name"; }
done

"$root/tests/contract/run" --build-dir "$build" --target bim=127.0.0.1:65051,sim=127.0.0.1:65056 \
  >"$run/two.txt" 2>&1 || { cat "$run/two.txt"; fail "the suite against an explicit list"; }
grep -q '^\[  FAILED' "$run/two.txt" && { cat "$run/two.txt"; fail "failures against the explicit list"; }
[ "$(grep -c '^\[       OK \] .*/\(bim\|sim\) ' "$run/two.txt")" -ge 10 ] || { cat "$run/two.txt"; fail "expected bim and sim only, 5 tests each"; }
grep -q '^\[       OK \] .*/planner ' "$run/two.txt" && fail "planner was checked but not named"

if "$root/tests/contract/run" --build-dir "$build" --target nosuch=127.0.0.1:1 >"$run/bad.txt" 2>&1; then
  fail "an unknown service name was accepted"
fi
grep -q "unknown service 'nosuch'" "$run/bad.txt" || { cat "$run/bad.txt"; fail "no reason for the refusal"; }
echo "contract_run_test: passed"
