# volseg on one shared Redis store (docs/deployment.md): Redis with AOF, two
# front ends (volseg-server --workers 0), N workers (volseg-worker) and a
# Prometheus that scrapes both front ends.
#   docker compose -f docker/compose.yaml up --build --scale volseg-worker=3
#   podman-compose -f docker/compose.yaml up   (after scripts/container.sh built the image)
# The client on the host, to either front end (any of them serves any job):
#   build/client/volseg submit MESH --server 127.0.0.1:50051 -o OUT
#   build/client/volseg jobs list --server 127.0.0.1:50052
name: volseg
services:
  redis:
    image: redis:7.2-bookworm
    # appendfsync always: an accepted job is on disk before the client hears so.
    command: [redis-server, --appendonly, "yes", --appendfsync, always, --save, ""]
    volumes:
      - redis-data:/data
    healthcheck:
      test: [CMD, redis-cli, ping]
      interval: 5s
      timeout: 3s
      retries: 5
    restart: unless-stopped

  volseg-server:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: localhost/volseg:latest
    command: &frontend
      - --listen=0.0.0.0:50051
      - --http-listen=0.0.0.0:8080   # REST, /metrics, /healthz, /readyz
      - --store=redis://redis:6379
      - --workers=0                  # a front end: the workers below run the jobs
      - --queue-size=${VOLSEG_QUEUE_SIZE:-64}
      - --visibility-s=${VOLSEG_VISIBILITY_S:-10}
      - --log-json
    ports:
      - "127.0.0.1:50051:50051"   # gRPC
      - "127.0.0.1:8080:8080"     # HTTP
    # The image's HEALTHCHECK runs `volseg health` against 127.0.0.1:50051
    # (NOT_SERVING while Redis is unreachable or the server drains).
    read_only: true
    tmpfs: [/tmp]
    stop_signal: SIGTERM
    stop_grace_period: 30s        # nothing to finish: queued and running jobs stay in Redis
    restart: unless-stopped
    depends_on:
      redis:
        condition: service_healthy

  volseg-server-b:
    image: localhost/volseg:latest
    command: *frontend
    ports:
      - "127.0.0.1:50052:50051"
      - "127.0.0.1:8081:8080"
    read_only: true
    tmpfs: [/tmp]
    stop_signal: SIGTERM
    stop_grace_period: 30s
    restart: unless-stopped
    depends_on:
      redis:
        condition: service_healthy

  volseg-worker:
    image: localhost/volseg:latest
    entrypoint: [volseg-worker]
    command:
      - --store=redis://redis:6379
      - --workers=${VOLSEG_WORKERS:-2}
      - --visibility-s=${VOLSEG_VISIBILITY_S:-10}
      - --log-json
    deploy:
      replicas: ${VOLSEG_WORKER_REPLICAS:-2}
    # No listener, so the image's gRPC HEALTHCHECK does not apply; a worker that
    # dies is restarted, and its job runs again elsewhere after --visibility-s.
    healthcheck:
      disable: true
    read_only: true
    tmpfs: [/tmp]
    stop_signal: SIGTERM
    stop_grace_period: 300s       # SIGTERM: the running job finishes (a second signal hands it back)
    restart: unless-stopped
    depends_on:
      redis:
        condition: service_healthy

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

volumes:
  redis-data:
