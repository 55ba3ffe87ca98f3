#!/usr/bin/env bash
# Proves the browser check can fail: each broken fixture must be rejected for
# its own reason, and the good fixture (plus any report given as $1) must pass.
#   tools/browser-check/selftest.sh [report.html]
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$here/run.sh" --install
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
status=0

expect_fail() { # fixture, text the failure line must contain
  local name="$1" want="$2" msg
  if msg="$(node "$here/check.js" "$here/fixtures/$name" "$out/$name.png" 2>&1)"; then
    echo "selftest: FAIL: $name was accepted but must be rejected ($want)"; status=1
  elif [[ "$msg" != *"$want"* ]]; then
    echo "selftest: FAIL: $name rejected for the wrong reason: $msg"; status=1
  else
    echo "selftest: ok: $name rejected: $msg"
  fi
}
expect_pass() { # page
  local msg
  if msg="$(node "$here/check.js" "$1" "$out/$(basename "$1").png" 2>&1)"; then
    echo "selftest: ok: $(basename "$1") accepted"
  else
    echo "selftest: FAIL: $(basename "$1") must pass: $msg"; status=1
  fi
}

expect_fail script-error.html "script error"
expect_fail blank-canvas.html "is blank"
expect_fail network.html "network request"
expect_pass "$here/fixtures/good.html"
if [[ $# -ge 1 ]]; then expect_pass "$1"; fi
# the report's label layout: labels never overlap each other or the readout
if msg="$(node "$here/layout-test.js" "$here/../../src/report/assets/report.js" 2>&1)"; then
  echo "selftest: ok: $msg"
else
  echo "selftest: FAIL: $msg"; status=1
fi
[[ $status -eq 0 ]] && echo "selftest: all cases behave" || echo "selftest: FAILED"
exit $status
