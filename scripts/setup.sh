#!/usr/bin/env bash
# Installs, from Debian's packages only, what musel needs to build, test and run.
# Idempotent: packages already present are not touched and apt is not called at all.
set -euo pipefail

packages=(
  build-essential cmake pkg-config python3
  libeigen3-dev libyaml-cpp-dev nlohmann-json3-dev libcli11-dev libfmt-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  gnuplot-nox graphviz
  libenki-dev libasio-dev libssl-dev zlib1g-dev
  python3-dev pybind11-dev python3-numpy python3-scipy python3-pytest python3-networkx
  # The DCM's live view (docs/live-view.md): cpp-httplib; Node.js (its npm) bundles the page
  # from the npm registry; Debian's Chromium runs the browser tests.
  libcpp-httplib-dev nodejs chromium
  # The event-based YAML reader (libyaml).
  libyaml-dev
  # The binary plant reader's fast CRC-32 (optional: zlib's otherwise).
  libisal-dev
  # The distributed engine (docs/scale.md): PETSc over Open MPI.
  petsc-dev libopenmpi-dev openmpi-bin
)
# Optional extras for fuzzing (clang/libFuzzer); `scripts/setup.sh --fuzz`.
if [[ "${1:-}" == "--fuzz" ]]; then packages+=(clang libclang-rt-14-dev); fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if [[ ${#missing[@]} -eq 0 ]]; then
  exit 0
fi

sudo=""
if [[ $(id -u) -ne 0 ]]; then sudo="sudo"; fi
echo "setup: installing ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
$sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
