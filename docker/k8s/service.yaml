# How clients reach volseg-server. Every front end serves every job (they share
# the Redis store), so no affinity: any ready pod answers any call, and per-
# request balancing (an L7 proxy, a mesh, client-side round_robin over the
# headless Service) is fine. appProtocol: grpc (port name grpc) tells meshes and
# ingress controllers the port carries gRPC over HTTP/2.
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
