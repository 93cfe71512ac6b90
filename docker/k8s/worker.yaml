# volseg-worker pods: run the jobs of the shared queue, no listener. SIGTERM:
# no new job, the running one finishes (within terminationGracePeriodSeconds),
# exit 0; a pod killed harder has its job run again by another pod after
# VOLSEG_VISIBILITY_S. hpa.yaml scales this Deployment on the queue depth.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: volseg-worker
  labels:
    app.kubernetes.io/name: volseg-worker
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: volseg-worker
  template:
    metadata:
      labels:
        app.kubernetes.io/name: volseg-worker
    spec:
      terminationGracePeriodSeconds: 300
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile: {type: RuntimeDefault}
      containers:
        - name: volseg-worker
          image: localhost/volseg:latest
          imagePullPolicy: IfNotPresent
          command: [volseg-worker]
          envFrom:
            - configMapRef: {name: volseg-server-config}
          args:
            - --store=$(VOLSEG_STORE)
            - --workers=$(VOLSEG_WORKERS)
            - --visibility-s=$(VOLSEG_VISIBILITY_S)
            - --retention-s=$(VOLSEG_RETENTION_S)
            - --log-level=$(VOLSEG_LOG_LEVEL)
            - --log-json
          # One running job peaks at about a core and holds its input and tet mesh.
          resources:
            requests: {cpu: "2", memory: 2Gi}
            limits: {cpu: "2", memory: 4Gi}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          volumeMounts:
            - {name: tmp, mountPath: /tmp}
      volumes:
        - name: tmp
          emptyDir: {sizeLimit: 1Gi}
