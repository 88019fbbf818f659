#!/usr/bin/env bash
# `sitenav plan route` locally on the IFC file and through sitenav-planner (which fetches the building
# from sitenav-bim) prints the same candidates, a choice and sub-tasks that end at the target; a route
# between storeys climbs a staircase; `sitenav plan eval` prints BLEU, ROUGE-L and Token F1.
set -euo pipefail
bin=$(cd "${SITENAV_BIN_DIR:?set SITENAV_BIN_DIR to build/bin}" && pwd)
sample=${1:?usage: plan_cli_test.sh SAMPLE.ifc}
dir=$(mktemp -d)
pids=()
cleanup() { for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; rm -rf "$dir"; }
trap cleanup EXIT
fail() { echo "plan_cli_test: FAIL: $*" >&2; tail -n 20 "$dir"/*.log >&2 2>/dev/null || true; exit 1; }

# start NAME ARGS...: runs build/bin/NAME on free ports, sets $port to its gRPC port.
start() {
  local name=$1; shift
  "$bin/$name" --grpc_port=0 --metrics_port=0 "$@" 2>"$dir/$name.log" &
  pids+=($!)
  port=""
  for _ in $(seq 200); do grep -q '"grpc_port"' "$dir/$name.log" && break; sleep 0.05; done
  port=$(grep -o '"grpc_port":[0-9]*' "$dir/$name.log" | head -n 1 | cut -d: -f2 || true)
  [ -n "$port" ] || fail "$name did not start"
  "$bin/sitenav" health --wait_s=10 "127.0.0.1:$port" >/dev/null || fail "$name is not SERVING"
}

"$bin/sitenav" plan route --building="$sample" --from=H101 --to=H205 --k=4 >"$dir/local.txt" || fail "local route"
grep -q '^candidates   4$' "$dir/local.txt" || fail "no 4 candidates: $(cat "$dir/local.txt")"
grep -q '^chosen       route-' "$dir/local.txt" || fail "no choice"
grep -q 'stairs up' "$dir/local.txt" || fail "no candidate climbs the stairs"
last=$(grep -E '^     goal ' "$dir/local.txt" | tail -n 1)
[[ "$last" == *"goal H205 "* ]] || fail "the last sub-task does not end at H205: $last"

start sitenav-bim --data_dir="$dir/bim"
bim=$port
"$bin/sitenav" bim ingest "$sample" --out="$dir/ingested" --server="127.0.0.1:$bim" >"$dir/ingest.txt" || fail "ingest"
id=$(grep -o 'building [0-9a-f]\{64\}' "$dir/ingest.txt" | head -n 1 | cut -d' ' -f2)
[ -n "$id" ] || fail "no building id: $(cat "$dir/ingest.txt")"
start sitenav-planner --bim_addr="127.0.0.1:$bim"
"$bin/sitenav" plan route --building="$id" --from=H101 --to=H205 --k=4 --server="127.0.0.1:$port" >"$dir/remote.txt" \
  || fail "route through the service: $(cat "$dir/remote.txt")"
diff <(grep -A1 '^  route-' "$dir/local.txt") <(grep -A1 '^  route-' "$dir/remote.txt") || fail "local and service candidates differ"
grep -q 'fallback FALLBACK_REASON_NOT_CONFIGURED' "$dir/remote.txt" || fail "the service does not say the VLM is not configured"
if "$bin/sitenav" plan route --building="$id" --from=H999 --to=H205 --server="127.0.0.1:$port" 2>"$dir/bad.txt"; then
  fail "an unknown start was accepted"
fi
grep -q 'start_code' "$dir/bad.txt" || fail "the error does not name start_code: $(cat "$dir/bad.txt")"

printf 'a b c d e f\nthe door the hall\n' >"$dir/hyp.txt"
printf 'a x c e f y g\nthe hall door\n' >"$dir/ref.txt"
"$bin/sitenav" plan eval --hyp="$dir/hyp.txt" --ref="$dir/ref.txt" >"$dir/eval.txt" || fail "eval"
# ROUGE-L: (8/13 + 4/7) / 2 = 0.593; Token F1: (8/13 + 6/7) / 2 = 0.736.
grep -q '^ROUGE-L F1   0.593$' "$dir/eval.txt" || fail "ROUGE-L: $(cat "$dir/eval.txt")"
grep -q '^Token F1     0.736$' "$dir/eval.txt" || fail "Token F1: $(cat "$dir/eval.txt")"
grep -q '^BLEU ' "$dir/eval.txt" || fail "no BLEU"
echo "plan_cli_test: OK"
