#!/usr/bin/env bash
# `sitenav vlm ask` against a running sitenav-vlm with no endpoint configured (the built-in baseline),
# with a frame `sitenav sim render` made of the sample building: the answer is typed, says it comes from
# the baseline, turns toward a goal on the left; a backend the service does not have is refused. The
# calls land in the trace file (--vlm_trace_path) with image hashes and no image data; a second
# sitenav-vlm replays that trace (--vlm_replay_trace) with the same answers and refuses an unseen request.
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

# start_vlm LOG ARGS...: starts sitenav-vlm on free ports, sets pid and port, waits until SERVING.
start_vlm() {
  local log=$1
  shift
  : >"$log"
  "$bin/sitenav-vlm" --grpc_port=0 --metrics_port=0 --vlm_base_url= --data_dir="$dir/data" "$@" 2>"$log" &
  pid=$!
  port=""
  for _ in $(seq 200); do grep -q '"grpc_port"' "$log" && break; sleep 0.05; done
  port=$(grep -o '"grpc_port":[0-9]*' "$log" | head -n 1 | cut -d: -f2 || true)
  [ -n "$port" ] || fail "sitenav-vlm did not start: $(tail -n 3 "$log")"
  "$bin/sitenav" health --wait_s=10 "127.0.0.1:$port" >/dev/null || fail "sitenav-vlm is not SERVING"
}
stop_vlm() {
  kill -TERM "$pid"
  wait "$pid" || fail "sitenav-vlm did not exit 0 after SIGTERM"
  pid=""
}
# The actions and rationale of an answer, for comparing answers.
answer_of() { /usr/bin/python3 -c 'import json,sys; r=json.load(sys.stdin); print(r.get("actions"), r.get("rationale"))'; }

start_vlm "$dir/vlm.log" --vlm_trace_path="$dir/trace/calls.jsonl"

# The issue's spelling: flags with separate values, --backend by name.
out=$("$bin/sitenav" vlm ask --task decide-actions --frames "$dir/frames" --subtask "Walk to door D103" \
  --goal=0.2,2.0 --backend baseline --server="127.0.0.1:$port") || fail "vlm ask: $out"
grep -q '"ACTION_TURN_LEFT"' <<<"$out" || fail "the baseline did not turn toward a goal on the left: $out"
grep -q 'VLM_BACKEND_KIND_BASELINE' <<<"$out" || fail "the answer does not say it is the baseline: $out"
recorded_left=$(answer_of <<<"$out")
out=$("$bin/sitenav" vlm ask --frames="$dir/frames" --subtask="Walk to door D103" --goal=3,-0.2 \
  --server="127.0.0.1:$port") || fail "vlm ask (default backend): $out"
recorded_ahead=$(answer_of <<<"$out")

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

out=$("$bin/sitenav" vlm backends --server="127.0.0.1:$port") || fail "vlm backends: $out"
grep -q '"is_default": true' <<<"$out" || fail "no default backend: $out"
grep -q '"BREAKER_STATE_CLOSED"' <<<"$out" || fail "no breaker state: $out"
out=$("$bin/sitenav" vlm calls --task decide-actions --server="127.0.0.1:$port") || fail "vlm calls: $out"
[ "$(grep -c '"call_id"' <<<"$out")" -eq 2 ] || fail "expected the two decide-actions calls: $out"
stop_vlm

# The trace: one line per call, image hashes, no image data.
trace="$dir/trace/calls.jsonl"
[ "$(wc -l <"$trace")" -eq 3 ] || fail "expected 3 trace lines, got $(wc -l <"$trace")"
sha=$(sha256sum "$(ls "$dir"/frames/* | head -n 1)" | cut -d' ' -f1)
grep -q "\"sha256\":\"$sha\"" "$trace" || fail "the trace lacks the frame's SHA-256 $sha"
if grep -q 'iVBORw0KGgo' "$trace"; then fail "the trace holds base64 PNG data"; fi
[ "$(stat -c %s "$trace")" -lt 20000 ] || fail "the trace is too large to be without images: $(stat -c %s "$trace") bytes"

# Replay: the same requests get the same answers without the backend that made them.
start_vlm "$dir/replay.log" --vlm_replay_trace="$trace"
out=$("$bin/sitenav" vlm ask --task decide-actions --frames "$dir/frames" --subtask "Walk to door D103" \
  --goal=0.2,2.0 --server="127.0.0.1:$port") || fail "replay: $out"
grep -q 'VLM_BACKEND_KIND_REPLAY' <<<"$out" || fail "the answer does not say it is replayed: $out"
[ "$(answer_of <<<"$out")" = "$recorded_left" ] || fail "replayed answer differs: $out vs $recorded_left"
out=$("$bin/sitenav" vlm ask --frames="$dir/frames" --subtask="Walk to door D103" --goal=3,-0.2 --backend replay \
  --server="127.0.0.1:$port") || fail "replay (--backend replay): $out"
[ "$(answer_of <<<"$out")" = "$recorded_ahead" ] || fail "replayed answer differs: $out vs $recorded_ahead"
if out=$("$bin/sitenav" vlm ask --frames="$dir/frames" --subtask="A sub-task never recorded" \
    --server="127.0.0.1:$port" 2>&1); then
  fail "a request the trace does not hold was answered: $out"
fi
grep -q "NOT_FOUND" <<<"$out" && grep -q "request sha256 [0-9a-f]\{64\}" <<<"$out" || fail "replay miss error: $out"
stop_vlm
echo "vlm_cli_test: passed"
