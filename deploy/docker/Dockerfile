# SiteNav images: one builder, a test target, and a runtime image with runtime libraries only.
#
# Build from the repository top (the context is the whole tree; .dockerignore keeps build/ and .git out):
#   tools/base-image        # once, on a machine with no registry: makes sitenav/debian:bookworm
#   docker build -f deploy/docker/Dockerfile --build-arg BASE_IMAGE=sitenav/debian:bookworm \
#     --target runtime -t sitenav/runtime .
#   docker build -f deploy/docker/Dockerfile --build-arg BASE_IMAGE=sitenav/debian:bookworm \
#     --target test -t sitenav/test .         # builds, then runs ctest
# Targets: builder (toolchain, -dev packages, build tree in /src/build), runtime (binaries in
# /usr/local/bin, user sitenav, volume /var/lib/sitenav), test (ctest in the builder).
# Always name --target: the last stage is `test`, and Docker's classic builder (used when buildx is not
# installed, as here) builds every stage before the target, so `test` comes last to keep it optional.
# Build arguments: BASE_IMAGE (default debian:bookworm-slim from a registry), BUILD_JOBS (parallel compile
# jobs; default: Ninja's choice), RUNTIME_EXTRA_PACKAGES (added to the derived runtime package list).
# Container networking: on this machine RUN steps reach the Debian mirror over the default bridge network;
# where they cannot (DNS or firewall on the bridge), add `--network host` to docker build.
# A service image is a few lines on top of runtime, e.g.:
#   FROM runtime AS bim
#   EXPOSE 50051 9101
#   ENTRYPOINT ["sitenav-bim"]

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
RUN cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release \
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

# Per-service targets (FROM runtime AS <service>) go here.

FROM builder AS test
# Tests labelled shared_data read ../shared/data/ifc, which lies outside the build context.
RUN ctest --test-dir build --output-on-failure -LE shared_data
