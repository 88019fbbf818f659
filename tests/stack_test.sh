#!/usr/bin/env bash
# The native stack end to end: `tools/stack up` brings all seven services to SERVING within 15 s,
# `sitenav health` agrees, `tools/stack down` stops every one gracefully. Runs on ports offset by 11000
# from the defaults and in its own run folder, so a stack a developer has running is left alone. The
# offset puts every port outside Linux's ephemeral range (32768-60999: gRPC 61050-61056, metrics
# 20100-20106), so no client connection on the machine can hold one of them.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bin=${SITENAV_BIN_DIR:-$root/build/bin}
run=$(mktemp -d)
export SITENAV_BIN_DIR=$bin SITENAV_RUN_DIR=$run SITENAV_STACK_PORT_OFFSET=11000 SITENAV_STACK_WAIT_S=15
fail() { echo "stack_test: FAIL: $*" >&2; exit 1; }
cleanup() { "$root/tools/stack" down >/dev/null 2>&1 || true; rm -rf "$run"; }
trap cleanup EXIT

# A health poll begun before the services exist must see them come up (fail-fast checks on a channel
# whose first connect was refused never reconnect, so the poll has to wait for the connection).
eval "$("$root/tools/stack" env)"
"$bin/sitenav" health --wait_s=15 >"$run/early_health.txt" 2>&1 &
early=$!
sleep 0.3

start=$(date +%s%N)
"$root/tools/stack" up || fail "tools/stack up"
elapsed_ms=$(( ($(date +%s%N) - start) / 1000000 ))
echo "stack_test: up in ${elapsed_ms} ms"
[ "$elapsed_ms" -lt 15000 ] || fail "up took ${elapsed_ms} ms (limit 15000)"

wait "$early" || fail "a health poll started before the stack never saw it SERVING: $(cat "$run/early_health.txt")"

"$root/tools/stack" status || fail "tools/stack status"

out=$("$bin/sitenav" health) || fail "sitenav health: $out"
echo "$out"
[ "$(grep -c ' SERVING$' <<<"$out")" -eq 7 ] || fail "expected 7 SERVING lines"
grep -q "127.0.0.1:61051" <<<"$out" || fail "sitenav health did not use the stack's addresses"

"$root/tools/stack" logs bim | grep -q '"message":"ready"' || fail "no ready line in the bim log"

"$root/tools/stack" down || fail "tools/stack down"
for pidfile in "$run"/pids/*.pid; do
  [ -e "$pidfile" ] && fail "pid file left behind: $pidfile"
done
if "$bin/sitenav" health --timeout_s=0.5 bim >/dev/null 2>&1; then fail "bim still answers after down"; fi
echo "stack_test: passed"
