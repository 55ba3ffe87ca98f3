#!/usr/bin/env bash
# Installs what the browser check needs (Debian's chromium, playwright-core
# from package-lock.json) when it is missing, then checks one page.
#   tools/browser-check/run.sh PAGE.html SCREENSHOT.png
#   tools/browser-check/run.sh --install      (only install)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
if [[ $# -ne 2 && "${1:-}" != "--install" ]]; then
  echo "usage: run.sh PAGE.html SCREENSHOT.png | run.sh --install" >&2; exit 2
fi
if [[ ! -x /usr/bin/chromium ]]; then
  echo "run.sh: installing chromium (Debian package)" >&2
  apt-get update >&2
  DEBIAN_FRONTEND=noninteractive apt-get install -y chromium >&2
fi
if [[ ! -d "$here/node_modules/playwright-core" ]]; then
  # never lets playwright fetch a browser of its own
  (cd "$here" && PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD=1 npm ci --no-audit --no-fund >&2)
fi
if [[ "$1" == "--install" ]]; then exit 0; fi
exec node "$here/check.js" "$1" "$2"
