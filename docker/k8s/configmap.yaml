# volseg-server options. The Deployment passes each key as a flag through
# $(VAR) expansion in its args, so a change here takes effect on the next
# rollout (kubectl rollout restart deployment/volseg-server).
apiVersion: v1
kind: ConfigMap
metadata:
  name: volseg-server-config
  labels:
    app.kubernetes.io/name: volseg-server
data:
  # Jobs run at once. Keep it at the CPU limit: 0 (one per core) would count the
  # node's cores, not the container's share.
  VOLSEG_WORKERS: "2"
  VOLSEG_QUEUE_SIZE: "64"
  VOLSEG_MAX_UPLOAD_MB: "256"
  VOLSEG_MAX_FACES: "5000000"
  VOLSEG_MAX_TETS: "5000000"
  VOLSEG_MAX_STREAMS: "64"
  # Finished results stay in this pod's memory: count them into the memory limit.
  VOLSEG_RETENTION_S: "3600"
  VOLSEG_RETENTION_MB: "1024"
  # finish: SIGTERM lets running jobs end (within terminationGracePeriodSeconds).
  VOLSEG_SHUTDOWN_MODE: "finish"
  VOLSEG_LOG_LEVEL: "info"
