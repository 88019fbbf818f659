# SiteNav images: one builder, a test target, and a runtime image with runtime libraries only.
#
# Build from the repository top (the context is the whole tree; .dockerignore keeps build/ and .git out):
#   tools/base-image        # once, on a machine with no registry: makes sitenav/debian:bookworm
#   docker build -f deploy/docker/Dockerfile --build-arg BASE_IMAGE=sitenav/debian:bookworm \
#     --target runtime -t sitenav/runtime .
#   docker build -f deploy/docker/Dockerfile --build-arg BASE_IMAGE=sitenav/debian:bookworm \
#     --target test -t sitenav/test .         # builds, then runs ctest
# Targets: builder (toolchain, -dev packages, build tree in /src/build), runtime (binaries in
# /usr/local/bin, user sitenav, volume /var/lib/sitenav), one per service (orchestrator, bim, planner,
# mapping, vlm, trigger, sim: runtime with that binary as entrypoint), prometheus (Debian's package with
# deploy/prometheus), client (Python client, tools/python), test (ctest in the builder). Grafana is not packaged by Debian: see docker-compose.yml.
# Always name --target: the last stage is `test`, and Docker's classic builder (used when buildx is not
# installed, as here) builds every stage before the target, so `test` comes last to keep it optional.
# Build arguments: BASE_IMAGE (default debian:bookworm-slim from a registry), BUILD_JOBS (parallel compile
# jobs; default: Ninja's choice), RUNTIME_EXTRA_PACKAGES (added to the derived runtime package list).
# Container networking: on this machine RUN steps reach the Debian mirror over the default bridge network;
# where they cannot (DNS or firewall on the bridge), add `--network host` to docker build.
# A service image is a few lines on top of runtime (FROM runtime AS bim, EXPOSE, ENTRYPOINT), below;
# docker-compose.yml builds each of them (docker compose build).

ARG BASE_IMAGE=debian:bookworm-slim

FROM ${BASE_IMAGE} AS builder
ENV DEBIAN_FRONTEND=noninteractive \
    LANG=C.UTF-8 \
    CCACHE_DISABLE=1
# The package layer depends on tools/setup alone, so source changes do not reinstall the toolchain.
COPY tools/setup /src/tools/setup
RUN /src/tools/setup && apt-get clean && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
ARG BUILD_JOBS=
# The images ship the services and the CLI only; the test target below adds the tests to this tree.
RUN cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DSITENAV_BUILD_TESTS=OFF -DSITENAV_BUILD_BENCHMARKS=OFF \
 && cmake --build build ${BUILD_JOBS:+--parallel ${BUILD_JOBS}}
# Stage what the runtime image takes: the SiteNav executables (stripped) and the Debian packages that own
# the shared libraries they link to (derived with ldd + dpkg, so the list follows the code).
ARG RUNTIME_EXTRA_PACKAGES="ca-certificates"
RUN set -eu; \
    mkdir -p /opt/sitenav/bin; \
    for f in build/bin/sitenav build/bin/sitenav-*; do \
      case "$f" in *test*) continue ;; esac; \
      if [ -f "$f" ] && [ -x "$f" ]; then install -m 755 -s "$f" /opt/sitenav/bin/; fi; \
    done; \
    ls /opt/sitenav/bin/* >/dev/null; \
    if ldd /opt/sitenav/bin/* | grep 'not found'; then echo "unresolved shared libraries" >&2; exit 1; fi; \
    ldd /opt/sitenav/bin/* | awk '$2 == "=>" && $3 ~ /^\// { print $3 }' | sort -u > /tmp/libs; \
    while read -r lib; do \
      for p in "$lib" "$(readlink -f "$lib")" "${lib#/usr}" "/usr$lib"; do \
        dpkg-query -S "$p" 2>/dev/null && break; \
      done || { echo "no package owns $lib" >&2; exit 1; }; \
    done < /tmp/libs > /tmp/owners; \
    awk -F': ' '!/^diversion/ { n = split($1, a, ", "); for (i = 1; i <= n; i++) { sub(/:.*/, "", a[i]); print a[i] } }' \
      /tmp/owners > /tmp/packages; \
    for p in $RUNTIME_EXTRA_PACKAGES; do echo "$p"; done >> /tmp/packages; \
    sort -u /tmp/packages > /opt/sitenav/runtime-packages; \
    echo "runtime packages:" $(cat /opt/sitenav/runtime-packages); \
    ls -l /opt/sitenav/bin

FROM ${BASE_IMAGE} AS runtime
ENV DEBIAN_FRONTEND=noninteractive \
    LANG=C.UTF-8
COPY --from=builder /opt/sitenav/runtime-packages /tmp/runtime-packages
RUN apt-get update -qq \
 && xargs -a /tmp/runtime-packages apt-get install -y -qq --no-install-recommends \
 && apt-get clean && rm -rf /var/lib/apt/lists/* /tmp/runtime-packages
RUN groupadd --system --gid 10001 sitenav \
 && useradd --system --uid 10001 --gid sitenav --home-dir /var/lib/sitenav --no-create-home \
      --shell /usr/sbin/nologin sitenav \
 && install -d -o sitenav -g sitenav -m 750 /var/lib/sitenav
COPY --from=builder /opt/sitenav/bin/ /usr/local/bin/
# sitenav-vlm's prompt templates (read at start-up; --prompt_dir / SITENAV_PROMPT_DIR).
COPY --from=builder /src/services/vlm_proxy/prompts/ /usr/local/share/sitenav/vlm_prompts/
ENV SITENAV_PROMPT_DIR=/usr/local/share/sitenav/vlm_prompts
USER sitenav
WORKDIR /var/lib/sitenav
VOLUME ["/var/lib/sitenav"]

# In containers the services listen on every interface and keep their state in the volume.
ENV SITENAV_LISTEN_HOST=0.0.0.0 \
    SITENAV_DATA_DIR=/var/lib/sitenav

# One image per service (docker-compose.yml and deploy/k8s use these targets): the runtime image with the
# service's binary as entrypoint. Health: `sitenav health <service> 127.0.0.1:<port>` (compose) or a
# native gRPC probe (Kubernetes).
FROM runtime AS orchestrator
EXPOSE 50050 9100
ENTRYPOINT ["sitenav-orchestrator"]

FROM runtime AS bim
EXPOSE 50051 9101
ENTRYPOINT ["sitenav-bim"]

FROM runtime AS planner
EXPOSE 50052 9102
ENTRYPOINT ["sitenav-planner"]

FROM runtime AS mapping
EXPOSE 50053 9103
ENTRYPOINT ["sitenav-mapping"]

FROM runtime AS vlm
EXPOSE 50054 9104
ENTRYPOINT ["sitenav-vlm"]

FROM runtime AS trigger
EXPOSE 50055 9105
ENTRYPOINT ["sitenav-trigger"]

FROM runtime AS sim
EXPOSE 50056 9106
ENTRYPOINT ["sitenav-sim"]

# The next two stages need no build tree; they come after the service targets so that Docker's classic
# builder, which builds every stage before the target, keeps `--target runtime` as lean as before
# (docker compose build builds them all anyway).
# Prometheus from Debian's package (no registry image needed), with SiteNav's scrape config and alert
# rules (deploy/prometheus). The compose file mounts the same files, so edits need no rebuild.
FROM ${BASE_IMAGE} AS prometheus
ENV DEBIAN_FRONTEND=noninteractive \
    LANG=C.UTF-8
RUN apt-get update -qq \
 && apt-get install -y -qq --no-install-recommends prometheus \
 && apt-get clean && rm -rf /var/lib/apt/lists/* \
 && install -d -o prometheus -g prometheus -m 750 /prometheus
COPY deploy/prometheus/prometheus.yml /etc/prometheus/prometheus.yml
COPY deploy/prometheus/rules/ /etc/prometheus/rules/
USER prometheus
WORKDIR /prometheus
VOLUME ["/prometheus"]
EXPOSE 9090
ENTRYPOINT ["/usr/bin/prometheus", "--config.file=/etc/prometheus/prometheus.yml", \
            "--storage.tsdb.path=/prometheus", "--web.listen-address=:9090"]

# The Python client (tools/python) with its stubs generated at build time, for benchmark Jobs
# (deploy/k8s/components/benchmark runs examples/run_benchmark.py) and scripted checks.
FROM ${BASE_IMAGE} AS client
ENV DEBIAN_FRONTEND=noninteractive \
    LANG=C.UTF-8 \
    SITENAV_PY_GEN_DIR=/opt/sitenav/python_gen
RUN apt-get update -qq \
 && apt-get install -y -qq --no-install-recommends python3 python3-grpcio python3-protobuf \
      protobuf-compiler protobuf-compiler-grpc grpc-proto \
 && apt-get clean && rm -rf /var/lib/apt/lists/*
COPY proto/ /opt/sitenav/proto/
COPY tools/python/ /opt/sitenav/tools/python/
RUN cd /opt/sitenav/tools/python && python3 -m sitenav._stubs "$SITENAV_PY_GEN_DIR" \
 && groupadd --system --gid 10001 sitenav \
 && useradd --system --uid 10001 --gid sitenav --no-create-home --shell /usr/sbin/nologin sitenav
USER sitenav
WORKDIR /opt/sitenav/tools/python
ENTRYPOINT ["python3"]

FROM builder AS test
# Tests labelled shared_data read ../shared/data/ifc, which lies outside the build context.
ARG BUILD_JOBS=
RUN cmake -S . -B build -DSITENAV_BUILD_TESTS=ON -DSITENAV_BUILD_BENCHMARKS=ON \
 && cmake --build build ${BUILD_JOBS:+--parallel ${BUILD_JOBS}} \
 && ctest --test-dir build --output-on-failure -LE shared_data
