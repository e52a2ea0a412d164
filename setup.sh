#!/usr/bin/env bash
# Installs the Debian 12 packages OrganBEM needs (when run as root), then configures and builds it in build/.
#   ./setup.sh             install what is missing, configure, build
#   ./setup.sh --no-build  only check/install the packages
# Idempotent: apt-get runs only when a package is missing; the build is incremental.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"

build=1
for arg in "$@"; do
  case "$arg" in
    --no-build) build=0 ;;
    -h|--help) sed -n '2,5s/^# \{0,1\}//p' "$(basename "${BASH_SOURCE[0]}")"; exit 0 ;;
    *) echo "setup.sh: unknown option '$arg' (try --help)" >&2; exit 2 ;;
  esac
done

packages=(
  build-essential cmake pkg-config ccache
  libeigen3-dev libopenblas-dev libassimp-dev libyaml-cpp-dev libopenmesh-dev nlohmann-json3-dev
  libbullet-dev libfcl-dev libccd-dev
  libgtest-dev libbenchmark-dev gnuplot-nox
  clang-14 libclang-rt-14-dev libomp-14-dev
)

missing=()
for p in "${packages[@]}"; do
  if [ "$(dpkg-query -W -f='${db:Status-Status}' "$p" 2>/dev/null)" != installed ]; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" -ne 0 ]; then
    echo "setup.sh: missing Debian packages: ${missing[*]}" >&2
    echo "Install them as root with:" >&2
    echo "  apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends ${missing[*]}" >&2
    exit 1
  fi
  echo "setup.sh: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update
  apt-get install -y --no-install-recommends "${missing[@]}"
fi

[ "$build" -eq 1 ] || exit 0

# ccache (CMakeLists.txt uses it when present) hashes the compiler command line, whose paths are absolute: with
# base_dir they count relative to this folder, and without hash_dir the working directory of a -g build is left out,
# so a clone in another folder reuses the cache. Kept when the caller sets them.
export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$PWD}" CCACHE_NOHASHDIR="${CCACHE_NOHASHDIR:-1}"

cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
cmake --build build -j"$(nproc)"
