#!/usr/bin/env bash
# `sitenav vlm ask` against a running sitenav-vlm with no endpoint configured (the built-in baseline),
# with a frame `sitenav sim render` made of the sample building: the answer is typed, says it comes from
# the baseline, turns toward a goal on the left; a backend the service does not have is refused.
set -euo pipefail
bin=$(cd "${SITENAV_BIN_DIR:?set SITENAV_BIN_DIR to build/bin}" && pwd)
sample=${1:?usage: vlm_cli_test.sh SAMPLE.ifc}
dir=$(mktemp -d)
pid=""
cleanup() { [ -n "$pid" ] && kill -TERM "$pid" 2>/dev/null; wait 2>/dev/null || true; rm -rf "$dir"; }
trap cleanup EXIT
fail() { echo "vlm_cli_test: FAIL: $*" >&2; [ -f "$dir/vlm.log" ] && tail -n 5 "$dir/vlm.log" >&2; exit 1; }

"$bin/sitenav" sim render --world="$sample" --profile=quadruped --pose=3,7.5,0,0 --out="$dir/frames" >/dev/null \
  || fail "sim render"
rm -f "$dir/frames/depth.png" "$dir/frames/semantic.png"   # the model gets the RGB frame

"$bin/sitenav-vlm" --grpc_port=0 --metrics_port=0 --vlm_base_url= 2>"$dir/vlm.log" &
pid=$!
for _ in $(seq 200); do grep -q '"grpc_port"' "$dir/vlm.log" && break; sleep 0.05; done
port=$(grep -o '"grpc_port":[0-9]*' "$dir/vlm.log" | head -n 1 | cut -d: -f2 || true)
[ -n "$port" ] || fail "sitenav-vlm did not start"
"$bin/sitenav" health --wait_s=10 "127.0.0.1:$port" >/dev/null || fail "sitenav-vlm is not SERVING"

out=$("$bin/sitenav" vlm ask --task=decide-actions --frames="$dir/frames" --subtask="Walk to door D103" \
  --goal=0.2,2.0 --server="127.0.0.1:$port") || fail "vlm ask: $out"
grep -q '"ACTION_TURN_LEFT"' <<<"$out" || fail "the baseline did not turn toward a goal on the left: $out"
grep -q 'VLM_BACKEND_KIND_BASELINE' <<<"$out" || fail "the answer does not say it is the baseline: $out"

out=$("$bin/sitenav" vlm ask --task=assess-traversability --frames="$dir/frames" --server="127.0.0.1:$port") \
  || fail "assess-traversability: $out"
grep -q '"LOCOMOTION_MODE_AIR"' <<<"$out" || fail "the baseline verdict is not the conservative fly: $out"

if out=$("$bin/sitenav" vlm ask --frames="$dir/frames" --subtask=x --backend=openai --server="127.0.0.1:$port" 2>&1); then
  fail "a backend the service does not have was accepted"
fi
grep -q "options.backend" <<<"$out" || fail "unknown backend error: $out"
if out=$("$bin/sitenav" vlm ask --frames="$dir/nothing" --subtask=x --server="127.0.0.1:$port" 2>&1); then
  fail "a missing frames folder was accepted"
fi
grep -q -- "--frames" <<<"$out" || fail "missing frames error: $out"

kill -TERM "$pid"
wait "$pid" || fail "sitenav-vlm did not exit 0 after SIGTERM"
pid=""
echo "vlm_cli_test: passed"
