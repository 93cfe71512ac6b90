# volseg-server pods, front ends on the shared Redis store (redis.yaml): gRPC on
# 50051 (volseg.v1, grpc.health.v1), HTTP on 8080 (REST, /metrics, /healthz,
# /readyz). They run no jobs (--workers 0); worker.yaml's pods do. Native gRPC probes need Kubernetes >= 1.24
# (GA in 1.27); they speak plaintext, so a TLS server needs exec probes running
# `volseg health --tls-ca ...` instead (docs/deployment.md).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: volseg-server
  labels:
    app.kubernetes.io/name: volseg-server
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: volseg-server
  strategy:
    type: RollingUpdate
    rollingUpdate: {maxUnavailable: 0, maxSurge: 1}
  template:
    metadata:
      labels:
        app.kubernetes.io/name: volseg-server
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "8080"
        prometheus.io/path: /metrics
    spec:
      # SIGTERM: health turns NOT_SERVING at once (readiness drops the pod) and the
      # process exits 0; its jobs are in Redis, so nothing waits for it.
      terminationGracePeriodSeconds: 30
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile: {type: RuntimeDefault}
      containers:
        - name: volseg-server
          image: localhost/volseg:latest
          imagePullPolicy: IfNotPresent
          envFrom:
            - configMapRef: {name: volseg-server-config}
          args:
            - --listen=0.0.0.0:50051
            - --http-listen=0.0.0.0:8080
            - --store=$(VOLSEG_STORE)
            - --workers=0
            - --visibility-s=$(VOLSEG_VISIBILITY_S)
            - --queue-size=$(VOLSEG_QUEUE_SIZE)
            - --max-upload-mb=$(VOLSEG_MAX_UPLOAD_MB)
            - --max-faces=$(VOLSEG_MAX_FACES)
            - --max-tets=$(VOLSEG_MAX_TETS)
            - --max-streams=$(VOLSEG_MAX_STREAMS)
            - --retention-s=$(VOLSEG_RETENTION_S)
            - --retention-mb=$(VOLSEG_RETENTION_MB)
            - --shutdown-mode=$(VOLSEG_SHUTDOWN_MODE)
            - --log-level=$(VOLSEG_LOG_LEVEL)
            - --log-json
          ports:
            - {name: grpc, containerPort: 50051, protocol: TCP}
            - {name: http, containerPort: 8080, protocol: TCP}
          # Ready: the Segmentation service is SERVING (NOT_SERVING from SIGTERM on,
          # and while Redis is unreachable).
          readinessProbe:
            grpc: {port: 50051, service: volseg.v1.Segmentation}
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 2
          # Alive: the server answers health at all (also while Redis is down: it
          # reconnects by itself); only a wedged one is restarted.
          livenessProbe:
            grpc: {port: 50051}
            initialDelaySeconds: 5
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 3
          # Let endpoints and load balancers drop the pod before SIGTERM arrives.
          lifecycle:
            preStop:
              exec: {command: ["sleep", "5"]}
          # Uploads are decoded here before they go to Redis; results pass through
          # on their way to clients. Measure with your meshes.
          resources:
            requests: {cpu: "1", memory: 1Gi}
            limits: {cpu: "2", memory: 2Gi}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          volumeMounts:
            - {name: tmp, mountPath: /tmp}
      volumes:
        - name: tmp
          emptyDir: {sizeLimit: 1Gi}
