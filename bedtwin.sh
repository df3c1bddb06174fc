#!/usr/bin/env bash
# BedTwin entry point: setup | build | test | demo | clean
# Idempotent: installs only missing Debian packages (apt-get update only then),
# configures once, and rebuilds incrementally.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
BUILD="${BEDTWIN_BUILD_DIR:-$ROOT/build}"
JOBS="${BEDTWIN_JOBS:-$(nproc)}"

# Debian packages the build, tests and demo need (python3-paraview: pvpython checks that our
# output files load in ParaView; prometheus: promtool checks our /metrics; python3-h5py: the
# run files open in h5py; clang: the libFuzzer target; chromium: the dashboard test).
PACKAGES=(
  build-essential cmake ninja-build pkg-config ccache
  libeigen3-dev libspectra-dev libboost-dev libboost-system-dev nlohmann-json3-dev
  libsqlite3-dev libhdf5-dev libgtest-dev libgmock-dev libbenchmark-dev
  libcli11-dev libspdlog-dev libfmt-dev libfftw3-dev libnlopt-cxx-dev libcairo2-dev libqhull-dev
  clang libclang-rt-14-dev
  libssl-dev python3 python3-h5py python3-matplotlib
  paraview python3-paraview prometheus chromium fonts-dejavu-core
)

log() { printf '\033[1m[bedtwin]\033[0m %s\n' "$*" >&2; }

ensure_packages() {
  local missing=()
  for p in "${PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ ${#missing[@]} -eq 0 ]; then
    return 0
  fi
  log "installing missing packages: ${missing[*]}"
  local SUDO=""
  if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
}

# x86-64-v4 (AVX-512 F/BW/CD/DQ/VL) when this CPU has it, else x86-64-v3 (AVX2, FMA, BMI2),
# else the portable x86-64-v2. The build runs where it was built; BEDTWIN_ARCH overrides (for
# example BEDTWIN_ARCH=x86-64-v2 for a binary to copy to older machines). On the dense bed the
# v4 build is about 5 % faster than v3 with the same results bit for bit (docs/benchmarks.md).
pick_arch() {
  if [ -n "${BEDTWIN_ARCH:-}" ]; then echo "$BEDTWIN_ARCH"; return; fi
  local flags
  flags="$(grep -m1 '^flags' /proc/cpuinfo 2>/dev/null || true)"
  for f in avx2 fma bmi2 movbe; do
    case " $flags " in *" $f "*) ;; *) echo x86-64-v2; return ;; esac
  done
  for f in avx512f avx512bw avx512cd avx512dq avx512vl; do
    case " $flags " in *" $f "*) ;; *) echo x86-64-v3; return ;; esac
  done
  echo x86-64-v4
}

configure() {
  # A configure that failed half-way leaves a cache but no build files: configure again.
  if [ ! -f "$BUILD/CMakeCache.txt" ] || { [ ! -f "$BUILD/build.ninja" ] && [ ! -f "$BUILD/Makefile" ]; }; then
    local arch
    arch="$(pick_arch)"
    log "configuring $BUILD (Release, -march=$arch)"
    local gen=()
    command -v ninja >/dev/null && gen=(-G Ninja)
    local launcher=()
    command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
    cmake -S "$ROOT" -B "$BUILD" "${gen[@]}" "${launcher[@]}" -DCMAKE_BUILD_TYPE=Release -DBEDTWIN_ARCH="$arch"
    return
  fi
  # A build configured for another instruction set than this CPU's (or than BEDTWIN_ARCH asks)
  # is configured again, and rebuilt once.
  local arch cached
  arch="$(pick_arch)"
  cached="$(sed -n 's/^BEDTWIN_ARCH:STRING=//p' "$BUILD/CMakeCache.txt")"
  if [ "$cached" != "$arch" ]; then
    log "reconfiguring $BUILD for -march=$arch (it was built for -march=${cached:-default})"
    cmake "$BUILD" -DBEDTWIN_ARCH="$arch" > /dev/null
  fi
}

build() {
  configure
  log "building ($JOBS jobs)"
  cmake --build "$BUILD" -j "$JOBS"
}

setup() {
  ensure_packages
  build
}

run_tests() {
  setup
  log "running the test suite"
  ctest --test-dir "$BUILD" --output-on-failure -j "$JOBS" "$@"
}

demo() {
  setup
  exec "$ROOT/examples/demo.sh" "$BUILD/bin"
}

cmd="${1:-help}"
shift || true
case "$cmd" in
  setup) setup ;;
  build) build ;;
  test) run_tests "$@" ;;
  demo) demo "$@" ;;
  clean) rm -rf "$BUILD" ;;
  help|-h|--help)
    cat <<USAGE
usage: ./bedtwin.sh COMMAND
  setup   install missing Debian packages, configure and build (Release)
  test    setup, then run the whole test suite (ctest)
  demo    setup, then run the main job end to end and show the result
  build   incremental build only
  clean   remove the build directory
USAGE
    ;;
  *) echo "unknown command: $cmd (try ./bedtwin.sh help)" >&2; exit 2 ;;
esac
