# Example overlay: the base in namespace sitenav, with Prometheus scraping and the benchmark Job.
#   kubectl create namespace sitenav && kubectl apply -k deploy/k8s/overlays/example
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: sitenav
resources:
  - ../../base
components:
  - ../../components/prometheus
  - ../../components/benchmark
images:
  - {name: sitenav/orchestrator, newTag: dev}
