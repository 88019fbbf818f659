# SiteNav on Kubernetes: one Deployment + Service per service, the shared configuration, the data
# volumes of the stateful services (orchestrator, bim). Images are the compose images (sitenav/<service>);
# set a registry and tag with `images:` in an overlay.
#   kubectl apply -k deploy/k8s/base
#   kubectl apply -k deploy/k8s/overlays/example   # base + Prometheus scraping + benchmark Job
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
labels:
  - pairs: {app.kubernetes.io/part-of: sitenav}
resources:
  - config.yaml
  - orchestrator.yaml
  - bim.yaml
  - planner.yaml
  - mapping.yaml
  - vlm.yaml
  - trigger.yaml
  - sim.yaml
