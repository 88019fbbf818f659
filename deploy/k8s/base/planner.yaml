# sitenav-planner: stateless: more replicas are fine. gRPC 50052, /metrics 9102 (common/services.h).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: planner
  labels: {app.kubernetes.io/name: planner, app.kubernetes.io/part-of: sitenav}
spec:
  replicas: 1
  selector:
    matchLabels: {app.kubernetes.io/name: planner}
  template:
    metadata:
      labels: {app.kubernetes.io/name: planner, app.kubernetes.io/part-of: sitenav}
    spec:
      # Longer than --shutdown_grace_s (10) plus --drain_delay_s (5): SIGTERM drains, then the pod exits 0.
      terminationGracePeriodSeconds: 30
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile: {type: RuntimeDefault}
      containers:
        - name: planner
          image: sitenav/planner:dev
          imagePullPolicy: IfNotPresent
          ports:
            - {name: grpc, containerPort: 50052, protocol: TCP}
            - {name: metrics, containerPort: 9102, protocol: TCP}
          envFrom:
            - configMapRef: {name: sitenav-config}
          # Native gRPC probes (grpc.health.v1): NOT_SERVING until ready and while draining.
          startupProbe:
            grpc: {port: 50052}
            periodSeconds: 2
            failureThreshold: 30
          readinessProbe:
            grpc: {port: 50052}
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 2
          livenessProbe:
            grpc: {port: 50052}
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 6
          resources:
            requests: {cpu: 100m, memory: 256Mi}
            limits: {cpu: "1", memory: 1Gi}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          volumeMounts:
            - {name: data, mountPath: /var/lib/sitenav}
            - {name: tmp, mountPath: /tmp}
      volumes:
        - name: data
          emptyDir: {}
        - name: tmp
          emptyDir: {}
---
apiVersion: v1
kind: Service
metadata:
  name: planner
  labels: {app.kubernetes.io/name: planner, app.kubernetes.io/part-of: sitenav}
spec:
  selector: {app.kubernetes.io/name: planner}
  ports:
    - {name: grpc, port: 50052, targetPort: grpc, appProtocol: grpc}
    - {name: metrics, port: 9102, targetPort: metrics, appProtocol: http}
