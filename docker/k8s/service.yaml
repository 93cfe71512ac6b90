# How clients reach volseg-server. Jobs live in the memory of the pod that
# accepted them, so every call about a job (WatchJob, GetJob, FetchParts,
# CancelJob) must reach that same pod. Hence connection-level balancing, not
# per-request: a ClusterIP Service spreads TCP connections over ready pods and
# `volseg submit` keeps one HTTP/2 connection for upload, watch and fetch;
# sessionAffinity: ClientIP sends a client's later connections (`volseg jobs ...`)
# to the same pod. appProtocol: grpc (port name grpc) tells meshes and ingress
# controllers the port carries gRPC over HTTP/2; do not let them balance per
# request unless they also pin by job (see docs/deployment.md).
apiVersion: v1
kind: Service
metadata:
  name: volseg-server
  labels:
    app.kubernetes.io/name: volseg-server
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: volseg-server
  sessionAffinity: ClientIP
  sessionAffinityConfig:
    clientIP: {timeoutSeconds: 10800}
  ports:
    - {name: grpc, port: 50051, targetPort: grpc, protocol: TCP, appProtocol: grpc}
    - {name: http, port: 8080, targetPort: http, protocol: TCP, appProtocol: http}
---
# Headless: one DNS A record per ready pod (volseg-server-pods.NAMESPACE.svc), for
# Prometheus discovery and for tools that must address a given pod.
apiVersion: v1
kind: Service
metadata:
  name: volseg-server-pods
  labels:
    app.kubernetes.io/name: volseg-server
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: volseg-server
  ports:
    - {name: grpc, port: 50051, targetPort: grpc, protocol: TCP, appProtocol: grpc}
    - {name: http, port: 8080, targetPort: http, protocol: TCP, appProtocol: http}
