#!/usr/bin/env bash
# Installs Debian's Chromium for the end-to-end studio tests (Playwright drives it via
# executable_path=/usr/bin/chromium; no browser is ever downloaded by Playwright).
set -euo pipefail
if [ -x /usr/bin/chromium ]; then
    exit 0
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
    SUDO="sudo"
fi
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium
/usr/bin/chromium --version
