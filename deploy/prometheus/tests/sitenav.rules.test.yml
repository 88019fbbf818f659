# Unit tests of the alert rules: promtool test rules deploy/prometheus/tests/sitenav.rules.test.yml
rule_files:
  - ../rules/sitenav.rules.yml
evaluation_interval: 1m
tests:
  - interval: 1m
    input_series:
      - series: 'up{job="sitenav", service="sim", instance="sim:9106"}'
        values: '1 1 0 0 0 0'
      - series: 'up{job="sitenav", service="bim", instance="bim:9101"}'
        values: '1 1 1 1 1 1'
    alert_rule_test:
      - eval_time: 5m
        alertname: SitenavServiceDown
        exp_alerts:
          - exp_labels: {severity: critical, job: sitenav, service: sim, instance: "sim:9106"}
            exp_annotations:
              summary: "SiteNav sim is down"
              description: "Prometheus cannot scrape sim:9106 (sim) for 1 minute."
  - interval: 1m
    input_series:
      - series: 'grpc_server_handled_total{job="sitenav", service="planner", grpc_code="OK"}'
        values: '0+90x20'
      - series: 'grpc_server_handled_total{job="sitenav", service="planner", grpc_code="Unavailable"}'
        values: '0+10x20'
      - series: 'grpc_server_handled_total{job="sitenav", service="bim", grpc_code="OK"}'
        values: '0+100x20'
      - series: 'grpc_server_handled_total{job="sitenav", service="bim", grpc_code="InvalidArgument"}'
        values: '0+50x20'
    alert_rule_test:
      - eval_time: 15m
        alertname: SitenavHighErrorRatio
        exp_alerts:
          - exp_labels: {severity: warning, service: planner}
            exp_annotations:
              summary: "SiteNav planner: 10% of calls fail"
              description: "More than 5% of planner's gRPC calls ended Unknown, DeadlineExceeded, ResourceExhausted, Internal, Unavailable or DataLoss over 5 minutes."
