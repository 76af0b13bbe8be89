#!/usr/bin/env bash
# Installs everything opportune needs to build, test and benchmark, from Debian 12's
# packages only. Idempotent: packages already present are not touched, and apt is only
# asked when something is missing. Used by the Makefile and .ci/run; `--build` (the
# Dockerfile's build stage) installs only what compiling the server and the CLI needs;
# `--no-npm` only Debian's packages, `--npm-only` only npm's (make test runs npm's
# while the builds compile).
set -euo pipefail

# Compiling opportune-server and the opportune CLI (`make build-server`).
build_packages=(
  g++ make cmake ninja-build pkg-config python3
  libabsl-dev libcli11-dev nlohmann-json3-dev liblzma-dev
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler
  libspdlog-dev libsqlite3-dev libhiredis-dev libssl-dev
)

packages=(
  build-essential cmake ninja-build pkg-config
  libabsl-dev          # Status/StatusOr, containers, synchronization, strings
  libgtest-dev libgmock-dev libbenchmark-dev
  libgmp-dev           # exact rationals: the oracle of the quantitative solver's tests
  libcli11-dev         # the command-line parser of the `opportune` tool
  nlohmann-json3-dev   # JSON export (and later the JSON model format)
  liblzma-dev          # reads PRISM exports compressed with xz (the QVBS models)
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler
  libspdlog-dev        # the server's logs (text or JSON lines)
  libsqlite3-dev       # the server's embedded session store
  libhiredis-dev redis-server   # the shared session store of several replicas (tests run redis)
  nginx                # the failover test routes gRPC through it, as deploy/nginx does
  libssl-dev           # SHA-256 of uploads; TLS comes with gRPC
  openssl              # the tests make their own TLS certificates
  python3-grpcio python3-protobuf python3-pytest   # the Python client and its tests
  python3-build python3-setuptools python3-wheel python3-venv mypy   # its wheel, checked
  clang-format clang-tidy
  # The container test (tests/deploy/container_test.sh): podman with runc, base images
  # made with debootstrap, the compose stack with podman-compose; its containers find
  # each other by name (redis, the replicas) through CNI's dnsname plugin, which podman
  # only recommends.
  podman runc debootstrap podman-compose uidmap slirp4netns fuse-overlayfs
  golang-github-containernetworking-plugin-dnsname
)

build_only=false
no_npm=false
if [ "${1:-}" = "--no-npm" ]; then no_npm=true; fi
if [ "${1:-}" = "--build" ]; then
  build_only=true
  packages=("${build_packages[@]}")
fi

# Node.js for the TypeScript client: Debian's, unless the machine has one already.
if ! $build_only && { ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; }; then
  packages+=(nodejs npm)
fi

# `--demo` adds what only the demo uses: Graphviz renders the preference graphs.
if [ "${1:-}" = "--demo" ]; then packages+=(graphviz); fi
# `--fuzz` adds clang 14 with libFuzzer (`make fuzz`); the tests replay the corpora
# without it.
if [ "${1:-}" = "--fuzz" ]; then packages+=(clang-14 libfuzzer-14-dev); fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done
npm_ci() {
  # From the lock files (npm's registry): the TypeScript client's packages, and the
  # offline validator of the Kubernetes manifests (deploy/k8s-validate).
  if $build_only || $no_npm; then return; fi
  local dir
  for dir in "$(dirname "$0")/../clients/typescript" "$(dirname "$0")/../deploy/k8s-validate"; do
    if [ ! -d "$dir/node_modules" ] || [ "$dir/package-lock.json" -nt "$dir/node_modules" ]; then
      (cd "$dir" && npm ci --no-audit --no-fund --loglevel=error && touch node_modules)
    fi
  done
}
if [ "${1:-}" = "--npm-only" ]; then
  npm_ci
  exit 0
fi
if [ ${#missing[@]} -eq 0 ]; then
  npm_ci
  exit 0
fi
echo "install-deps: installing ${missing[*]}"
sudo_cmd=()
if [ "$(id -u)" -ne 0 ]; then sudo_cmd=(sudo); fi
export DEBIAN_FRONTEND=noninteractive
"${sudo_cmd[@]}" apt-get update -qq
"${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
npm_ci
