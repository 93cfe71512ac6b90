# Redis for the multi-process setup, from Debian's redis-server package (7.0 in
# bookworm), so that scripts/container.sh needs no image registry: it builds this
# on the same base as docker/Dockerfile (an empty build context is enough).
# docker/compose.yaml names the registry's redis:7.2-bookworm instead.
ARG BASE_IMAGE=debian:bookworm-slim
FROM ${BASE_IMAGE}
ENV DEBIAN_FRONTEND=noninteractive
RUN apt-get update -qq \
 && apt-get install -y -qq --no-install-recommends redis-server \
 && rm -rf /var/lib/apt/lists/* /var/cache/apt/*.bin \
 && install -d -o redis -g redis /data
USER redis
WORKDIR /data
EXPOSE 6379
# As compose.yaml runs it: AOF with fsync per write, no RDB snapshots.
CMD ["redis-server", "--dir", "/data", "--appendonly", "yes", "--appendfsync", "always", "--save", "", \
     "--protected-mode", "no"]
