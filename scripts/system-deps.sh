#!/usr/bin/env bash
# System packages the Python wheels need but do not ship, installed with apt-get (Debian) when
# missing; CI and fresh machines run as root. On another machine it names what to install.
# - libusb-1.0-0: open3d loads it at import (required);
# - g++: torch.compile's C++ backend, for C-NTFields' compiled training step (required);
# - texlive-latex-base, texlive-latex-recommended: pdflatex and booktabs, for `make paper-pdf`
#   and the test that compiles the report's LaTeX;
# - chromium, chromium-driver: the headless browser of the HTML report's test.
# The last two are for tests that skip without them outside CI (about a minute of apt-get).
set -euo pipefail
required=() optional=()
ldconfig -p | grep -q 'libusb-1.0.so.0' || required+=(libusb-1.0-0)
command -v g++ >/dev/null || required+=(g++)
{ command -v pdflatex && kpsewhich booktabs.sty; } >/dev/null 2>&1 || optional+=(texlive-latex-base texlive-latex-recommended)
{ command -v chromium && command -v chromedriver; } >/dev/null 2>&1 || optional+=(chromium chromium-driver)
missing=("${required[@]}" "${optional[@]}")
[ ${#missing[@]} -eq 0 ] && exit 0
if [ "$(id -u)" -ne 0 ] || ! command -v apt-get >/dev/null; then
  echo "system-deps: install ${missing[*]} (Debian package names)" >&2
  [ ${#required[@]} -eq 0 ]   # only the required ones stop the install
  exit
fi
echo "installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -q >/dev/null
apt-get install -y -q --no-install-recommends "${missing[@]}" >/dev/null
