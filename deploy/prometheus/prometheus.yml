# Prometheus for the SiteNav compose stack: scrapes every service's /metrics and loads the alert rules.
# Targets are the compose service names; Kubernetes uses deploy/k8s/components/prometheus instead.
# Check: promtool check config deploy/prometheus/prometheus.yml
global:
  scrape_interval: 15s
  evaluation_interval: 15s

rule_files:
  - /etc/prometheus/rules/*.yml

scrape_configs:
  - job_name: sitenav
    # The services label their own series with `service` (sitenav_build_info, sitenav_service_serving);
    # keep theirs, and give every other series the same label from the target.
    honor_labels: true
    static_configs:
      - targets: ["orchestrator:9100"]
        labels: {service: orchestrator}
      - targets: ["bim:9101"]
        labels: {service: bim}
      - targets: ["planner:9102"]
        labels: {service: planner}
      - targets: ["mapping:9103"]
        labels: {service: mapping}
      - targets: ["vlm:9104"]
        labels: {service: vlm}
      - targets: ["trigger:9105"]
        labels: {service: trigger}
      - targets: ["sim:9106"]
        labels: {service: sim}
  - job_name: prometheus
    static_configs:
      - targets: ["localhost:9090"]
