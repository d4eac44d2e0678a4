#!/usr/bin/env bash
# Idempotent set-up: CPU Vulkan driver (if needed), Chromium (browser test), .venv, torch,
# the package with its extras (tests, Ray, the operator page, the documentation build).
# A second run takes seconds: each step is skipped when its stamp is newer than its inputs.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
VENV=$ROOT/.venv
PY=${PYTHON:-python3}
STAMP=$VENV/.setup-stamp

have_gpu() { command -v nvidia-smi >/dev/null 2>&1 && nvidia-smi -L >/dev/null 2>&1; }

sudo_() { if [ "$(id -u)" = 0 ]; then "$@"; elif command -v sudo >/dev/null; then sudo "$@"; else
  echo "setup: need root to run: $*" >&2; exit 1; fi; }

install_cpu_vulkan() {
  # SAPIEN refuses Debian 12's Mesa 22 lavapipe; Mesa 25 from bookworm-backports works.
  if dpkg-query -W -f='${Version}' mesa-vulkan-drivers 2>/dev/null | grep -qE '^(2[4-9]|[3-9][0-9])\.'; then
    return 0
  fi
  if [ ! -r /etc/os-release ] || ! grep -q 'VERSION_CODENAME=bookworm' /etc/os-release; then
    echo "setup: no GPU found and this is not Debian 12 (bookworm)." >&2
    echo "setup: SAPIEN needs a Vulkan driver: install Mesa >= 24 lavapipe (mesa-vulkan-drivers)" >&2
    echo "setup: and libvulkan1 with your package manager, then run this again." >&2
    exit 1
  fi
  echo "setup: installing Mesa lavapipe (CPU Vulkan) from bookworm-backports"
  if ! grep -rqs 'bookworm-backports' /etc/apt/sources.list /etc/apt/sources.list.d/; then
    sudo_ tee /etc/apt/sources.list.d/bookworm-backports.sources >/dev/null <<SRC
Types: deb
URIs: http://deb.debian.org/debian
Suites: bookworm-backports
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
SRC
  fi
  sudo_ env DEBIAN_FRONTEND=noninteractive apt-get update -q
  sudo_ env DEBIAN_FRONTEND=noninteractive apt-get install -y -q -t bookworm-backports \
    mesa-vulkan-drivers libvulkan1 libegl1 libgl1
}

install_browser() {
  # pile operate's end-to-end test drives a system Chromium through Playwright.
  if command -v chromium >/dev/null || command -v chromium-browser >/dev/null \
      || command -v google-chrome >/dev/null; then
    return 0
  fi
  if command -v apt-get >/dev/null; then
    echo "setup: installing Chromium (the browser test of pile operate)"
    sudo_ env DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium \
      || { sudo_ env DEBIAN_FRONTEND=noninteractive apt-get update -q \
           && sudo_ env DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium; } \
      || echo "setup: could not install Chromium: the browser test will skip" >&2
  else
    echo "setup: no Chromium found: install one (or .venv/bin/playwright install chromium)" \
      "for the browser test of pile operate" >&2
  fi
}

if ! have_gpu; then install_cpu_vulkan; fi
install_browser

if [ ! -x "$VENV/bin/python" ]; then
  echo "setup: creating $VENV"
  "$PY" -m venv "$VENV"
fi
if [ ! -f "$STAMP" ] || [ pyproject.toml -nt "$STAMP" ] || [ scripts/setup.sh -nt "$STAMP" ]; then
  "$VENV/bin/pip" install -q --upgrade pip
  if have_gpu; then
    "$VENV/bin/pip" install -q "torch==2.13.0"
  else
    "$VENV/bin/pip" install -q "torch==2.13.0+cpu" \
      || "$VENV/bin/pip" install -q "torch==2.13.0"
  fi
  # The build backend's notes (editable mode, ...) go to a log; shown only when pip fails.
  "$VENV/bin/pip" install -q -e ".[test,ray,operate,docs,offline]" 2> "$VENV/pip-install.log" \
    || { cat "$VENV/pip-install.log" >&2; exit 1; }
  touch "$STAMP"
fi
echo "setup: ok ($("$VENV/bin/python" -c 'import sys; print(sys.version.split()[0])'))"
