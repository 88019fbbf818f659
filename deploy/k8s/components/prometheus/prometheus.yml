# Prometheus inside the cluster: every pod of every SiteNav service, found through the SRV records of the
# headless <service>-metrics Services (metrics-services.yaml) in this namespace.
global:
  scrape_interval: 15s
  evaluation_interval: 15s
rule_files:
  - /etc/prometheus/sitenav.rules.yml
scrape_configs:
  - job_name: sitenav
    honor_labels: true
    dns_sd_configs:
      - type: SRV
        refresh_interval: 30s
        names:
          - _metrics._tcp.orchestrator-metrics
          - _metrics._tcp.bim-metrics
          - _metrics._tcp.planner-metrics
          - _metrics._tcp.mapping-metrics
          - _metrics._tcp.vlm-metrics
          - _metrics._tcp.trigger-metrics
          - _metrics._tcp.sim-metrics
    relabel_configs:
      - source_labels: [__meta_dns_name]
        regex: _metrics\._tcp\.([a-z]+)-metrics.*
        target_label: service
