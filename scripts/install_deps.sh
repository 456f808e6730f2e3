#!/usr/bin/env bash
# Installs what taxel needs to build and test on Debian 12, if anything is missing.
set -euo pipefail
packages=(cmake g++ make libsuitesparse-dev libprotobuf-dev protobuf-compiler
          libgtest-dev libbenchmark-dev libcli11-dev nlohmann-json3-dev
          libeigen3-dev libnanoflann-dev zlib1g-dev pkg-config
          python3 python3-dev python3-numpy python3-pytest pybind11-dev
          slurm-wlm munge)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "installing: ${missing[*]}"
  sudo_cmd=""
  [ "$(id -u)" -ne 0 ] && sudo_cmd="sudo"
  $sudo_cmd apt-get update -qq
  # Through env, so that the variable reaches apt-get under sudo too (sudo resets the environment).
  $sudo_cmd env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
fi
