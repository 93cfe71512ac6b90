# The shared job store: one Redis 7 with AOF (fsync on every write, so an
# accepted job survives a crash) on a persistent volume. To use an external
# Redis instead (a managed one, or the print farm's own), drop this file from
# kustomization.yaml and set VOLSEG_STORE in configmap.yaml to its URL; one
# instance, not a cluster (docs/service.md, "Several processes").
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: volseg-redis
  labels:
    app.kubernetes.io/name: volseg-redis
spec:
  serviceName: volseg-redis
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: volseg-redis
  template:
    metadata:
      labels:
        app.kubernetes.io/name: volseg-redis
    spec:
      terminationGracePeriodSeconds: 30
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 999   # the redis image's user
        runAsGroup: 999
        fsGroup: 999
        seccompProfile: {type: RuntimeDefault}
      containers:
        - name: redis
          image: redis:7.2-bookworm
          args: [--appendonly, "yes", --appendfsync, always, --save, "", --dir, /data]
          ports:
            - {name: redis, containerPort: 6379, protocol: TCP}
          readinessProbe:
            exec: {command: [redis-cli, ping]}
            periodSeconds: 5
          livenessProbe:
            tcpSocket: {port: redis}
            initialDelaySeconds: 10
            periodSeconds: 10
          # Memory: every retained result (VOLSEG_RETENTION_MB) plus queued uploads.
          resources:
            requests: {cpu: 500m, memory: 2Gi}
            limits: {cpu: "1", memory: 4Gi}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          volumeMounts:
            - {name: data, mountPath: /data}
  volumeClaimTemplates:
    - metadata:
        name: data
      spec:
        accessModes: [ReadWriteOnce]
        resources:
          requests: {storage: 10Gi}
---
apiVersion: v1
kind: Service
metadata:
  name: volseg-redis
  labels:
    app.kubernetes.io/name: volseg-redis
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: volseg-redis
  ports:
    - {name: redis, port: 6379, targetPort: redis, protocol: TCP}
