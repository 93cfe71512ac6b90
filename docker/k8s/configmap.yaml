# volseg options. The Deployments (front ends and workers) pass each key as a
# flag through $(VAR) expansion in their args, so a change here takes effect on
# the next rollout (kubectl rollout restart deployment/volseg-server
# deployment/volseg-worker).
apiVersion: v1
kind: ConfigMap
metadata:
  name: volseg-server-config
  labels:
    app.kubernetes.io/name: volseg-server
data:
  # The shared job store (redis.yaml's StatefulSet, or your own Redis 7).
  VOLSEG_STORE: "redis://volseg-redis:6379"
  # A worker pod that stops heartbeating this long has its job run elsewhere.
  VOLSEG_VISIBILITY_S: "10"
  # Jobs run at once per worker pod. Keep it at the worker's CPU limit: 0 (one
  # per core) would count the node's cores, not the container's share.
  VOLSEG_WORKERS: "2"
  VOLSEG_QUEUE_SIZE: "64"
  VOLSEG_MAX_UPLOAD_MB: "256"
  VOLSEG_MAX_FACES: "5000000"
  VOLSEG_MAX_TETS: "5000000"
  VOLSEG_MAX_STREAMS: "64"
  # Finished results stay in Redis this long / within this budget.
  VOLSEG_RETENTION_S: "3600"
  VOLSEG_RETENTION_MB: "1024"
  # Front ends: with Redis a shutdown cancels nothing either way.
  VOLSEG_SHUTDOWN_MODE: "finish"
  VOLSEG_LOG_LEVEL: "info"
