#!/usr/bin/env bash
# `sitenav bim ingest` locally and through a running sitenav-bim write the same products; the service
# keeps buildings across a restart; list and delete work; a broken file fails with its line named.
set -euo pipefail
bin=$(cd "${SITENAV_BIN_DIR:?set SITENAV_BIN_DIR to build/bin}" && pwd)
sample=${1:?usage: bim_cli_test.sh SAMPLE.ifc}
dir=$(mktemp -d)
pid=""
cleanup() { [ -n "$pid" ] && kill -TERM "$pid" 2>/dev/null; wait 2>/dev/null || true; rm -rf "$dir"; }
trap cleanup EXIT
fail() { echo "bim_cli_test: FAIL: $*" >&2; [ -f "$dir/bim.log" ] && tail -n 20 "$dir/bim.log" >&2; exit 1; }

start() {
  : >"$dir/bim.log"
  "$bin/sitenav-bim" --grpc_port=0 --metrics_port=0 --data_dir="$dir/data" 2>"$dir/bim.log" &
  pid=$!
  for _ in $(seq 200); do grep -q '"grpc_port"' "$dir/bim.log" && break; sleep 0.05; done
  port=$(grep -o '"grpc_port":[0-9]*' "$dir/bim.log" | head -n 1 | cut -d: -f2 || true)
  [ -n "$port" ] || fail "sitenav-bim did not start"
  "$bin/sitenav" health --wait_s=10 "127.0.0.1:$port" >/dev/null || fail "sitenav-bim is not SERVING"
}
stop() { kill -TERM "$pid"; wait "$pid" || fail "sitenav-bim did not exit 0 after SIGTERM"; pid=""; }

"$bin/sitenav" bim ingest "$sample" --out="$dir/local" >"$dir/local.txt" || fail "local ingest"
start
"$bin/sitenav" bim ingest "$sample" --out="$dir/remote" --server="127.0.0.1:$port" --chunk_kb=64 >"$dir/remote.txt" \
  || fail "ingest through the service: $(cat "$dir/remote.txt")"

for f in building.json scene_graph.json world.glb floor_0.png floor_1.png floor_2.png; do
  [ -s "$dir/local/$f" ] || fail "local ingest wrote no $f"
done
# The same files both ways (building.json differs only in the ingestion time).
for f in scene_graph.json world.glb floor_0.png floor_1.png floor_2.png; do
  cmp -s "$dir/local/$f" "$dir/remote/$f" || fail "$f differs between local and --server ingestion"
done
diff <(grep -v '"ingest_time_unix_s"' "$dir/local/building.json") \
     <(grep -v '"ingest_time_unix_s"' "$dir/remote/building.json") >/dev/null || fail "building.json differs"
# The summaries agree on every count.
diff <(grep -E '^(storeys|spaces|doors|connections|windows|columns|stairs|walls) ' "$dir/local.txt") \
     <(grep -E '^(storeys|spaces|doors|connections|windows|columns|stairs|walls) ' "$dir/remote.txt") \
  || fail "the summaries differ"
grep -q '^spaces       29 (rooms 16, hallways 7, staircases 6)' "$dir/local.txt" || fail "summary: $(cat "$dir/local.txt")"
id=$(grep -o 'building [0-9a-f]\{64\}' "$dir/remote.txt" | cut -d' ' -f2)
[ "$id" = "$(sha256sum "$sample" | cut -d' ' -f1)" ] || fail "the building id is not the file's SHA-256"

# A restart keeps the building; ingesting again is recognised.
stop
start
"$bin/sitenav" bim list --server="127.0.0.1:$port" | grep -q "^$id " || fail "the building is gone after a restart"
"$bin/sitenav" bim ingest "$sample" --server="127.0.0.1:$port" | grep -q "already ingested" \
  || fail "a second ingestion of the same file was not recognised"

# A broken file: a clear error naming the line, exit 1, and the service still serves.
head -c 20000 "$sample" >"$dir/truncated.ifc"
if out=$("$bin/sitenav" bim ingest "$dir/truncated.ifc" --server="127.0.0.1:$port" 2>&1); then
  fail "a truncated file was accepted"
fi
grep -q "INVALID_ARGUMENT" <<<"$out" && grep -q "line " <<<"$out" || fail "truncated file error: $out"
if out=$("$bin/sitenav" bim ingest "$dir/truncated.ifc" 2>&1); then fail "a truncated file was accepted locally"; fi
grep -q "line " <<<"$out" || fail "local truncated file error: $out"

"$bin/sitenav" bim delete "$id" --server="127.0.0.1:$port" >/dev/null || fail "delete"
if "$bin/sitenav" bim list --server="127.0.0.1:$port" | grep -q "^$id "; then fail "the deleted building is listed"; fi
[ ! -e "$dir/data/buildings/$id" ] || fail "the deleted building's files remain"
stop
echo "bim_cli_test: passed"
