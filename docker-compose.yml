# The SiteNav stack in containers: the seven services (one image per service, targets of
# deploy/docker/Dockerfile), Prometheus (Debian's package, deploy/prometheus) and, in the `grafana`
# profile, Grafana (provisioned from deploy/grafana).
#
#   tools/base-image                                  # once, where no registry is reachable
#   export SITENAV_BASE_IMAGE=sitenav/debian:bookworm  # (elsewhere leave it unset: debian:bookworm-slim)
#   docker compose build && docker compose up -d      # or docker-compose (v1, Debian's package)
#   docker compose ps                                 # every service "healthy" (sitenav health)
#   tests/contract/run --target localhost             # the contract suite against the containers
#   docker compose down -v                            # stop, remove the data volumes
#
# Ports are published on 127.0.0.1 only, with the native stack's numbers (gRPC 50050-50056, /metrics
# 9100-9106, Prometheus 9090): clients, `sitenav` and tests/contract/run work unchanged; stop a native
# stack first (tools/stack down).
#
# Settings (environment or an .env file next to this one):
#   SITENAV_BASE_IMAGE        base of every image (default debian:bookworm-slim)
#   SITENAV_IMAGE_TAG         tag of the images built (default dev)
#   SITENAV_LOG_LEVEL         debug, info, warning, error (default info)
#   SITENAV_VLM_BASE_URL      OpenAI-compatible endpoint, e.g. http://host.docker.internal:8000/v1;
#                             unset = the built-in baseline backend
#   SITENAV_VLM_MODEL         model name sent to the endpoint, e.g. Qwen/Qwen3-VL-8B-Instruct
#   SITENAV_VLM_API_KEY_FILE  file holding the endpoint's key (default deploy/compose/vlm_api_key.empty:
#                             no key)
#   SITENAV_BUILD_JOBS        parallel compile jobs of the image build (default: Ninja's choice)
#   SITENAV_GRAFANA_IMAGE     Grafana image for the `grafana` profile (default grafana/grafana-oss:10.4.2;
#                             needs a registry, or a local image of that name)
# Grafana is not packaged by Debian, so it cannot be built from the local base: `docker compose
# --profile grafana up -d` needs SITENAV_GRAFANA_IMAGE to be pullable or already loaded
# (docker load). Without it the stack and Prometheus (http://127.0.0.1:9090) run as usual, and
# deploy/grafana/dashboards/sitenav.json can be imported into any Grafana.
#
# The file uses the Compose Specification subset that both `docker compose` (v2) and `docker-compose`
# 1.29 (Debian 12) accept: no `version:` key, long depends_on with conditions, profiles, file secrets.

x-build: &build
  context: .
  dockerfile: deploy/docker/Dockerfile
  args:
    BASE_IMAGE: ${SITENAV_BASE_IMAGE:-debian:bookworm-slim}
    BUILD_JOBS: ${SITENAV_BUILD_JOBS:-}

# What every SiteNav service shares: read-only root file system (state in the data volume, scratch in
# a tmpfs), peers by compose service name, logs as JSON lines on stderr (docker compose logs).
x-service: &service
  read_only: true
  tmpfs:
    - /tmp
  restart: unless-stopped
  stop_grace_period: 15s
  environment: &environment
    SITENAV_LISTEN_HOST: 0.0.0.0
    SITENAV_DATA_DIR: /var/lib/sitenav
    SITENAV_LOG_LEVEL: ${SITENAV_LOG_LEVEL:-info}
    SITENAV_SHUTDOWN_GRACE_S: "10"
    SITENAV_ORCHESTRATOR_ADDR: orchestrator:50050
    SITENAV_BIM_ADDR: bim:50051
    SITENAV_PLANNER_ADDR: planner:50052
    SITENAV_MAPPING_ADDR: mapping:50053
    SITENAV_VLM_ADDR: vlm:50054
    SITENAV_TRIGGER_ADDR: trigger:50055
    SITENAV_SIM_ADDR: sim:50056
  networks:
    - sitenav

# Health: `sitenav health NAME ADDR` exits 0 only when the service answers SERVING.
x-healthcheck: &healthcheck
  interval: 5s
  timeout: 4s
  retries: 5
  start_period: 20s

services:
  bim:
    <<: *service
    build:
      <<: *build
      target: bim
    image: sitenav/bim:${SITENAV_IMAGE_TAG:-dev}
    ports: ["127.0.0.1:50051:50051", "127.0.0.1:9101:9101"]
    volumes: ["bim-data:/var/lib/sitenav"]
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "sitenav", "health", "--timeout_s=3", "bim", "127.0.0.1:50051"]

  vlm:
    <<: *service
    build:
      <<: *build
      target: vlm
    image: sitenav/vlm:${SITENAV_IMAGE_TAG:-dev}
    environment:
      <<: *environment
      SITENAV_VLM_BASE_URL: ${SITENAV_VLM_BASE_URL:-}
      SITENAV_VLM_MODEL: ${SITENAV_VLM_MODEL:-}
    # The key file becomes SITENAV_VLM_API_KEY inside the process only (empty file: no key).
    entrypoint:
      - /bin/sh
      - -c
      - 'if [ -s /run/secrets/vlm_api_key ]; then SITENAV_VLM_API_KEY=$$(cat /run/secrets/vlm_api_key); export SITENAV_VLM_API_KEY; fi; exec sitenav-vlm "$$@"'
      - sitenav-vlm
    secrets: [vlm_api_key]
    # An endpoint on the host (vLLM, Ollama, llama.cpp) is http://host.docker.internal:PORT/v1.
    extra_hosts: ["host.docker.internal:host-gateway"]
    ports: ["127.0.0.1:50054:50054", "127.0.0.1:9104:9104"]
    volumes: ["vlm-data:/var/lib/sitenav"]
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "sitenav", "health", "--timeout_s=3", "vlm", "127.0.0.1:50054"]

  planner:
    <<: *service
    build:
      <<: *build
      target: planner
    image: sitenav/planner:${SITENAV_IMAGE_TAG:-dev}
    depends_on:
      bim: {condition: service_healthy}
      vlm: {condition: service_healthy}
    ports: ["127.0.0.1:50052:50052", "127.0.0.1:9102:9102"]
    volumes: ["planner-data:/var/lib/sitenav"]
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "sitenav", "health", "--timeout_s=3", "planner", "127.0.0.1:50052"]

  mapping:
    <<: *service
    build:
      <<: *build
      target: mapping
    image: sitenav/mapping:${SITENAV_IMAGE_TAG:-dev}
    ports: ["127.0.0.1:50053:50053", "127.0.0.1:9103:9103"]
    volumes: ["mapping-data:/var/lib/sitenav"]
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "sitenav", "health", "--timeout_s=3", "mapping", "127.0.0.1:50053"]

  trigger:
    <<: *service
    build:
      <<: *build
      target: trigger
    image: sitenav/trigger:${SITENAV_IMAGE_TAG:-dev}
    depends_on:
      vlm: {condition: service_healthy}
    ports: ["127.0.0.1:50055:50055", "127.0.0.1:9105:9105"]
    volumes: ["trigger-data:/var/lib/sitenav"]
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "sitenav", "health", "--timeout_s=3", "trigger", "127.0.0.1:50055"]

  sim:
    <<: *service
    build:
      <<: *build
      target: sim
    image: sitenav/sim:${SITENAV_IMAGE_TAG:-dev}
    depends_on:
      bim: {condition: service_healthy}
    ports: ["127.0.0.1:50056:50056", "127.0.0.1:9106:9106"]
    volumes: ["sim-data:/var/lib/sitenav"]
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "sitenav", "health", "--timeout_s=3", "sim", "127.0.0.1:50056"]

  orchestrator:
    <<: *service
    build:
      <<: *build
      target: orchestrator
    image: sitenav/orchestrator:${SITENAV_IMAGE_TAG:-dev}
    depends_on:
      bim: {condition: service_healthy}
      planner: {condition: service_healthy}
      mapping: {condition: service_healthy}
      vlm: {condition: service_healthy}
      trigger: {condition: service_healthy}
      sim: {condition: service_healthy}
    ports: ["127.0.0.1:50050:50050", "127.0.0.1:9100:9100"]
    volumes: ["orchestrator-data:/var/lib/sitenav"]
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "sitenav", "health", "--timeout_s=3", "orchestrator", "127.0.0.1:50050"]

  prometheus:
    build:
      <<: *build
      target: prometheus
    image: sitenav/prometheus:${SITENAV_IMAGE_TAG:-dev}
    read_only: true
    restart: unless-stopped
    depends_on:
      orchestrator: {condition: service_healthy}
    volumes:
      - ./deploy/prometheus/prometheus.yml:/etc/prometheus/prometheus.yml:ro
      - ./deploy/prometheus/rules:/etc/prometheus/rules:ro
      - prometheus-data:/prometheus
    ports: ["127.0.0.1:9090:9090"]
    networks: [sitenav]
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "promtool", "query", "instant", "http://127.0.0.1:9090", "up"]

  grafana:
    profiles: [grafana]
    image: ${SITENAV_GRAFANA_IMAGE:-grafana/grafana-oss:10.4.2}
    restart: unless-stopped
    depends_on:
      prometheus: {condition: service_healthy}
    environment:
      SITENAV_PROMETHEUS_URL: http://prometheus:9090
      GF_AUTH_ANONYMOUS_ENABLED: "true"
      GF_AUTH_ANONYMOUS_ORG_ROLE: Viewer
      GF_DASHBOARDS_DEFAULT_HOME_DASHBOARD_PATH: /var/lib/grafana/dashboards/sitenav/sitenav.json
    volumes:
      - ./deploy/grafana/provisioning:/etc/grafana/provisioning:ro
      - ./deploy/grafana/dashboards:/var/lib/grafana/dashboards/sitenav:ro
      - grafana-data:/var/lib/grafana
    ports: ["127.0.0.1:3000:3000"]
    networks: [sitenav]

secrets:
  vlm_api_key:
    file: ${SITENAV_VLM_API_KEY_FILE:-./deploy/compose/vlm_api_key.empty}

networks:
  sitenav: {}

volumes:
  orchestrator-data: {}
  bim-data: {}
  planner-data: {}
  mapping-data: {}
  vlm-data: {}
  trigger-data: {}
  sim-data: {}
  prometheus-data: {}
  grafana-data: {}
