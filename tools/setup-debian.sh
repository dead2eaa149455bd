#!/usr/bin/env bash
# Installs everything tribors needs to build, test and run on Debian 12, from Debian's archive
# only. Idempotent: re-running it installs nothing new. Run as root (or with sudo available).
set -euo pipefail

PACKAGES=(
  # build
  build-essential cmake ninja-build pkg-config clang-14 libclang-rt-14-dev lld clang-format python3
  # libraries
  libeigen3-dev libopencv-dev libopencv-contrib-dev nlohmann-json3-dev libcli11-dev
  libtomlplusplus-dev
  # camera drivers: GigE Vision (Aravis); V4L2 headers come with linux-libc-dev
  libaravis-dev linux-libc-dev
  # aravis-0.8.pc requires libusb-1.0 and zlib, which libaravis-dev does not pull in on Debian 12
  libusb-1.0-0-dev zlib1g-dev
  # cell I/O and service: Modbus TCP, GPIO (libgpiod 1.6 + gpioinfo/gpioset tools), systemd notify
  libmodbus-dev libgpiod-dev gpiod libsystemd-dev
  # the unit's offline checks (systemd-analyze, -sysusers, -tmpfiles) and the Debian package
  # (cpack -G DEB runs dpkg-shlibdeps)
  systemd dpkg-dev
  # optional: V4L2 device inspection (v4l2-ctl) when testing against vivid or real cameras
  v4l-utils
  # tests and benchmarks
  libgtest-dev libgmock-dev libbenchmark-dev
  # the PLC stand-in of the cell tests and of the demo (Debian's python3, /usr/bin/python3)
  python3-pymodbus python3-serial-asyncio
  # real camera sequences (GPL-2 data, read in place from /usr/share/visp-images-data)
  visp-images-data
)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#PACKAGES[@]} packages present"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "setup: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
