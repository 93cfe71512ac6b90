# volseg-server and a Prometheus that scrapes its metrics (docs/deployment.md).
#   docker compose -f docker/compose.yaml up --build
#   podman-compose -f docker/compose.yaml up   (after scripts/container.sh built the image)
# The client on the host: build/client/volseg submit MESH --server 127.0.0.1:50051 -o OUT
name: volseg
services:
  volseg-server:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: localhost/volseg:latest
    command:
      - --listen=0.0.0.0:50051
      - --http-listen=0.0.0.0:8080   # REST, /metrics, /healthz, /readyz
      - --workers=${VOLSEG_WORKERS:-2}
      - --queue-size=${VOLSEG_QUEUE_SIZE:-16}
      - --log-json
    ports:
      - "127.0.0.1:50051:50051"   # gRPC
      - "127.0.0.1:8080:8080"     # HTTP
    # The image's HEALTHCHECK runs `volseg health` against 127.0.0.1:50051.
    read_only: true
    tmpfs: [/tmp]
    stop_signal: SIGTERM
    stop_grace_period: 60s        # running jobs finish (--shutdown-mode finish)
    restart: unless-stopped

  prometheus:
    image: prom/prometheus:v2.53.0
    command:
      - --config.file=/etc/prometheus/prometheus.yml
      - --storage.tsdb.retention.time=7d
    volumes:
      - ./prometheus.yml:/etc/prometheus/prometheus.yml:ro
    ports:
      - "127.0.0.1:9090:9090"
    depends_on:
      volseg-server:
        condition: service_healthy
