#!/usr/bin/env bash
# Installs exactly the Debian 12 packages direx needs to build, test and run.
# Skips packages that are already present; safe to run repeatedly, as root
# (or with sudo available). Usage: deploy/install.sh [--with-test-tools]
set -euo pipefail

# Build and run time.
packages=(
  build-essential cmake pkg-config git
  libfastrtps-dev fastdds-tools            # Fast DDS 2.9 and the `fastdds` CLI (shm clean)
  libprotobuf-dev protobuf-compiler        # Protobuf 3.21
  libeigen3-dev                            # Eigen 3.4
  libsimbody-dev                           # Simbody 3.7
  libgtest-dev libgmock-dev libbenchmark-dev
  libcli11-dev libspdlog-dev nlohmann-json3-dev
  gnuplot-nox                              # report plots
  python3 python3-protobuf                 # independent decoder check of recordings
  pybind11-dev python3-dev python3-numpy   # learner Python bindings (learner/python)
  iproute2 procps                          # network namespaces and process tools in tests
  libwebsocketpp-dev libasio-dev           # live view bridge (standalone asio)
  openssl libssl-dev                       # DDS Security: `direx security init`, file checks
)
# npm brings the live view page's libraries at build time (monitor/web); a
# machine may already have a non-Debian Node.js with npm, which must not be
# replaced.
command -v npm >/dev/null 2>&1 || packages+=(nodejs npm)
if [[ "${1:-}" == "--with-test-tools" ]]; then
  packages+=(tcpdump clang-format)   # clang-format 14: the clang_format test
  packages+=(clang-14 libclang-rt-14-dev)  # libFuzzer targets (tests/fuzz/run.sh)
  # The live view test drives Debian's Chromium headless (playwright-core).
  packages+=(chromium)
  # A single-node Slurm for the sweep backend's test (tests/integration/sweep_slurm_test.cc
  # starts munged, slurmctld and slurmd itself, with a config of its own).
  packages+=(slurm-wlm munge)
  # Hosts of the multi-host test (tests/integration/hosts_test.cc): network
  # namespaces, each with its own sshd started by the test with keys it makes.
  packages+=(openssh-server openssh-client iproute2 fastdds-tools)
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if ((${#missing[@]} == 0)); then
  echo "install: all ${#packages[@]} packages present"
  exit 0
fi

sudo=""
if [[ $(id -u) -ne 0 ]]; then sudo="sudo"; fi
echo "install: installing ${#missing[@]} packages: ${missing[*]}"
$sudo apt-get update -qq
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
