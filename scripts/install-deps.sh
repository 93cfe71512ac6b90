#!/usr/bin/env bash
# Install every build and test dependency of volseg from Debian 12 packages.
# Idempotent: when everything is already installed it runs no apt command at all.
set -euo pipefail

PACKAGES=(
  # toolchain
  build-essential cmake ninja-build pkg-config ccache git
  # geometry core
  libtet1.5-dev libeigen3-dev libcgal-dev libgmp-dev libmpfr-dev
  libboost-dev libboost-graph-dev libtbb-dev
  # mesh formats
  libdraco-dev lib3mf-dev libzip-dev libexpat1-dev libtinyobjloader-dev draco
  # service (libssl-dev: SHA-256 of streamed parts; openssl: the TLS test's certificate)
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler libssl-dev openssl
  # REST face and /metrics (cpp-httplib, prometheus-cpp)
  libcpp-httplib-dev prometheus-cpp-dev
  # the Redis job store (libhiredis-dev) and its tests (redis-server, started by the tests themselves)
  libhiredis-dev redis-server
  # utilities
  libcli11-dev nlohmann-json3-dev libspdlog-dev libfmt-dev
  # tests, benchmarks, plots, real sample meshes
  libgtest-dev libgmock-dev libbenchmark-dev gnuplot-nox libcgal-demo
  # PrusaSlicer: its mesh check of the delivered part files (tests/delivery_test.cpp) and the
  # slicing test of painted 3MF output
  prusa-slicer
  # fuzzing (fuzz/, scripts/fuzz.sh): clang with libFuzzer and the sanitizer runtimes
  # (draco, above, gives draco_encoder for fuzz/make_seeds.py and the formats tests)
  clang libclang-rt-14-dev
  # docker/check-manifests.py (compose/k8s YAML check; containers themselves need podman or docker)
  python3-yaml
)

# npm runs the OpenAPI linter (scripts/lint-openapi.sh): Debian's nodejs + npm unless a
# Node.js with npm (e.g. NodeSource's, which bundles npm) is already there.
if ! command -v npm >/dev/null 2>&1; then PACKAGES+=(nodejs npm); fi

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi

echo "install-deps: installing ${#missing[@]} missing packages: ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
