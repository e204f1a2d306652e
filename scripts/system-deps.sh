#!/usr/bin/env bash
# System libraries the Python wheels need but do not ship: open3d loads libusb-1.0 at import.
# Installs them with apt-get when missing (CI and fresh machines run as root).
set -euo pipefail
if ! ldconfig -p | grep -q 'libusb-1.0.so.0'; then
  echo "installing libusb-1.0-0 (needed by open3d)"
  export DEBIAN_FRONTEND=noninteractive
  apt-get install -y -q libusb-1.0-0 >/dev/null 2>&1 || { apt-get update -q >/dev/null && apt-get install -y -q libusb-1.0-0 >/dev/null; }
fi
