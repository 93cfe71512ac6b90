# Prometheus scraping volseg-server's HTTP face (GET /metrics on --http-listen).
# In docker/compose.yaml the front ends are the host names volseg-server and
# volseg-server-b (both report the shared queue's depth); for a server
# on the host (podman --network host, or Debian's `prometheus` package) use
# 127.0.0.1:8080 instead.
global:
  scrape_interval: 15s
  evaluation_interval: 15s
scrape_configs:
  - job_name: volseg-server
    metrics_path: /metrics
    static_configs:
      - targets: ["volseg-server:8080", "volseg-server-b:8080"]
