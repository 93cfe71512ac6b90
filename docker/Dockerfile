# volseg-server image: build on Debian 12 with the README's dependency script,
# run on a slim Debian 12 with only the shared libraries the binaries load, as
# a non-root user. Build from the repository root:
#   docker build -f docker/Dockerfile -t volseg:latest .
# podman without a registry: scripts/container.sh (docs/deployment.md).

# Build and runtime base images; scripts/container.sh sets both to a local
# mmdebstrap import (localhost/debian:bookworm-slim) when no registry is reachable.
ARG BASE_IMAGE=debian:bookworm
ARG RUNTIME_IMAGE=debian:bookworm-slim

# ---- build -------------------------------------------------------------------
FROM ${BASE_IMAGE} AS build
# Parallel compile jobs (the whole project takes 20-40 min on 2 cores when cold).
ARG JOBS=2
ENV DEBIAN_FRONTEND=noninteractive

# The dependency layer depends only on the script, so source edits keep it cached.
COPY scripts/install-deps.sh /src/scripts/install-deps.sh
RUN /src/scripts/install-deps.sh && rm -rf /var/lib/apt/lists/*

# Only what the library, server and client need (no tests, benchmarks or build dirs).
COPY CMakeLists.txt CMakePresets.json /src/
COPY core /src/core
COPY proto /src/proto
COPY server /src/server
COPY client /src/client
COPY samples /src/samples
COPY docker/runtime-packages.sh /src/docker/runtime-packages.sh

# ccache in a build cache mount (BuildKit and buildah both keep it between builds).
ENV CCACHE_DIR=/ccache CCACHE_MAXSIZE=3G
RUN --mount=type=cache,target=/ccache,id=volseg-ccache \
    cmake -S /src -B /build -G Ninja -DCMAKE_BUILD_TYPE=Release \
          -DVOLSEG_BUILD_TESTS=OFF -DVOLSEG_BUILD_BENCH=OFF \
 && ninja -C /build -j "${JOBS}" volseg volseg-server volseg-worker \
 && cmake --install /build --prefix /opt/volseg --strip \
 && { ccache --show-stats || true; }
RUN test -x /opt/volseg/bin/volseg-server && test -x /opt/volseg/bin/volseg-worker && test -x /opt/volseg/bin/volseg \
 && /src/docker/runtime-packages.sh /opt/volseg/bin/volseg-server /opt/volseg/bin/volseg-worker /opt/volseg/bin/volseg \
      > /opt/volseg/runtime-packages.txt \
 && echo "runtime packages:" $(cat /opt/volseg/runtime-packages.txt)

# ---- runtime -----------------------------------------------------------------
FROM ${RUNTIME_IMAGE} AS runtime
ENV DEBIAN_FRONTEND=noninteractive
COPY --from=build /opt/volseg/runtime-packages.txt /usr/local/share/volseg/runtime-packages.txt
RUN apt-get update -qq \
 && xargs -a /usr/local/share/volseg/runtime-packages.txt \
      apt-get install -y -qq --no-install-recommends \
 && rm -rf /var/lib/apt/lists/* /var/cache/apt/*.bin \
 && groupadd --system --gid 10001 volseg \
 && useradd --system --uid 10001 --gid 10001 --home-dir /var/lib/volseg --create-home \
      --shell /usr/sbin/nologin volseg
COPY --from=build /opt/volseg/bin/volseg-server /opt/volseg/bin/volseg-worker /opt/volseg/bin/volseg /usr/local/bin/
COPY --from=build /src/samples /usr/local/share/volseg/samples
# Nothing the binaries load may be missing from the slim image.
RUN ! ldd /usr/local/bin/volseg-server /usr/local/bin/volseg-worker /usr/local/bin/volseg | grep -F "not found" \
 && volseg-server --version && volseg-worker --version && volseg --version

USER 10001:10001
WORKDIR /var/lib/volseg
# 50051: gRPC (volseg.v1, grpc.health.v1, reflection). 8080: HTTP (REST, /metrics,
# /healthz, /readyz) once the server is started with --http-listen 0.0.0.0:8080.
EXPOSE 50051 8080
# `volseg health` reads VOLSEG_SERVER; change both when the server listens elsewhere.
ENV VOLSEG_SERVER=127.0.0.1:50051
HEALTHCHECK --interval=10s --timeout=5s --start-period=5s --retries=3 \
  CMD ["volseg", "health", "--quiet", "--timeout", "3"]
STOPSIGNAL SIGTERM
# Workers (docs/deployment.md): the same image with the entrypoint volseg-worker.
ENTRYPOINT ["volseg-server"]
CMD ["--listen", "0.0.0.0:50051"]
