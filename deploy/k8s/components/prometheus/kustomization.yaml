# Component: Prometheus scraping for SiteNav. Marks every SiteNav pod for scraping (prometheus.io/*
# annotations, for a Prometheus you already run with Kubernetes discovery) and adds a Prometheus of our own
# (the sitenav/prometheus image, Debian's package) that finds every pod through the SRV records of headless
# <service>-metrics Services, with the alert rules of
# deploy/prometheus/rules (sitenav.rules.yml here is a copy; deploy_test checks they are equal).
apiVersion: kustomize.config.k8s.io/v1alpha1
kind: Component
resources:
  - prometheus.yaml
  - metrics-services.yaml
configMapGenerator:
  - name: sitenav-prometheus
    files:
      - prometheus.yml
      - sitenav.rules.yml
patches:
  - target:
      kind: Deployment
      labelSelector: app.kubernetes.io/part-of=sitenav,app.kubernetes.io/component!=monitoring
    path: scrape-annotations.yaml
