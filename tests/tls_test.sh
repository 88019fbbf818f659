#!/usr/bin/env bash
# TLS end to end with the real binaries: a service started with a certificate and a client CA serves
# mutual TLS; `sitenav health` gets through with a client certificate signed by that CA and is refused
# without one, with an unknown CA, or in plaintext.
set -euo pipefail
bin=$(cd "${SITENAV_BIN_DIR:?set SITENAV_BIN_DIR to build/bin}" && pwd)
dir=$(mktemp -d)
pid=""
cleanup() { [ -n "$pid" ] && kill -TERM "$pid" 2>/dev/null; wait 2>/dev/null || true; rm -rf "$dir"; }
trap cleanup EXIT
fail() { echo "tls_test: FAIL: $*" >&2; [ -f "$dir/bim.log" ] && cat "$dir/bim.log" >&2; exit 1; }
cd "$dir"

ca() { openssl req -x509 -newkey rsa:2048 -nodes -days 2 -subj "/CN=$1" -keyout "$1.key" -out "$1.pem" 2>/dev/null; }
leaf() {  # name, CA, subjectAltName
  openssl req -newkey rsa:2048 -nodes -subj "/CN=$1" -keyout "$1.key" -out "$1.csr" 2>/dev/null
  printf 'subjectAltName=%s\n' "$3" >"$1.ext"
  openssl x509 -req -in "$1.csr" -CA "$2.pem" -CAkey "$2.key" -CAcreateserial -days 2 -extfile "$1.ext" \
    -out "$1.pem" 2>/dev/null
}
ca sitenav-ca
ca other-ca
leaf server sitenav-ca "IP:127.0.0.1,DNS:localhost"
leaf client sitenav-ca "DNS:sitenav-client"
leaf stranger other-ca "DNS:stranger"

"$bin/sitenav-bim" --grpc_port=0 --metrics_port=0 --data_dir="$dir/data" --tls_cert_file=server.pem --tls_key_file=server.key \
  --tls_client_ca_file=sitenav-ca.pem 2>bim.log &
pid=$!
for _ in $(seq 100); do grep -q '"message":"ready"' bim.log && break; sleep 0.05; done
port=$(grep -o '"grpc_port":[0-9]*' bim.log | head -n 1 | cut -d: -f2 || true)
[ -n "$port" ] || fail "bim did not start"
grep -q '"tls":true' bim.log || fail "bim does not say it serves TLS"

health() { "$bin/sitenav" health --timeout_s=2 "$@" "127.0.0.1:$port"; }
health --tls_ca_file=sitenav-ca.pem --tls_cert_file=client.pem --tls_key_file=client.key |
  grep -q ' SERVING$' || fail "mutual TLS with a good client certificate"
if health --tls_ca_file=sitenav-ca.pem >/dev/null 2>&1; then fail "a client without certificate got through"; fi
if health --tls_ca_file=sitenav-ca.pem --tls_cert_file=stranger.pem --tls_key_file=stranger.key >/dev/null 2>&1; then
  fail "a client certificate from an unknown CA got through"
fi
if health --tls_ca_file=other-ca.pem --tls_cert_file=client.pem --tls_key_file=client.key >/dev/null 2>&1; then
  fail "the client trusted a server certificate from a CA it was not given"
fi
if health >/dev/null 2>&1; then fail "a plaintext client got through"; fi
out=$(health --tls_ca_file=missing.pem 2>&1) && fail "a missing CA file was accepted"
grep -q "tls_ca_file" <<<"$out" || fail "the error for a missing CA file does not name --tls_ca_file: $out"

kill -TERM "$pid"
wait "$pid" || fail "bim did not exit 0 after SIGTERM"
pid=""
echo "tls_test: passed"
