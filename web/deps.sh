#!/usr/bin/env bash
# `make web-deps`: what the browser test (tests/test_web.py) needs besides web/node_modules: Node.js >= 20
# and Chromium. Chromium is Debian's package (no browser download): installed with apt-get when missing
# and we are root (CI, containers); otherwise this fails naming what to install. CHROMIUM=/path overrides.
set -euo pipefail
if ! command -v node >/dev/null; then
  echo "web/deps.sh: the page and its test need Node.js >= 20 with npm (Debian: apt-get install -y nodejs npm)" >&2
  exit 1
fi
major=$(node -p 'process.versions.node.split(".")[0]')
if [ "$major" -lt 20 ]; then
  echo "web/deps.sh: Node.js $(node --version) is too old; web/ needs >= 20" >&2
  exit 1
fi
chromium=${CHROMIUM:-/usr/bin/chromium}
if [ -x "$chromium" ]; then
  exit 0
fi
if [ -n "${CHROMIUM:-}" ]; then
  echo "web/deps.sh: CHROMIUM=$CHROMIUM is not an executable" >&2
  exit 1
fi
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  echo "web/deps.sh: installing Debian's chromium for the browser test (apt-get, about a minute)"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq chromium >/dev/null
  [ -x "$chromium" ] && exit 0
  echo "web/deps.sh: apt-get installed chromium but there is no $chromium" >&2
  exit 1
fi
echo "web/deps.sh: the browser test needs Chromium at $chromium: install Debian's package" \
     "(sudo apt-get install -y chromium) or set CHROMIUM=/path/to/chromium" >&2
exit 1
