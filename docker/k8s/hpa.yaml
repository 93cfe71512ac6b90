# Worker pods follow the queue: volseg_queue_depth (jobs waiting in the shared
# queue; every front end reports the same value on /metrics) as an External
# metric, so that each worker pod has about 2 jobs waiting. Needs an external
# metrics API, e.g. prometheus-adapter with the rule in docs/deployment.md (or
# KEDA's prometheus scaler with the same query).
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: volseg-worker
  labels:
    app.kubernetes.io/name: volseg-worker
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: volseg-worker
  minReplicas: 1
  maxReplicas: 16
  metrics:
    - type: External
      external:
        metric:
          name: volseg_queue_depth
        target:
          type: AverageValue
          averageValue: "2"
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300   # jobs take minutes: do not drop workers on a short lull
