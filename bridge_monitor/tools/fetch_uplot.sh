#!/usr/bin/env bash
# Re-fetch the operator page's plotting library (uPlot) from the npm registry into
# bridge_monitor/bridge_monitor/live_page/vendor/, checking it against the pin record PIN.json
# there (name, version, the registry's sha512 integrity of the tarball). Needs npm and python3.
#   bridge_monitor/tools/fetch_uplot.sh            # fetch the pinned version, verify, copy
#   bridge_monitor/tools/fetch_uplot.sh --check    # only verify the vendored files' sha256
set -euo pipefail
vendor="$(cd "$(dirname "${BASH_SOURCE[0]}")/../bridge_monitor/live_page/vendor" && pwd)"
pin() { python3 -c "import json,sys; print(json.load(open('$vendor/PIN.json'))$1)"; }
name="$(pin "['name']")"; version="$(pin "['version']")"; integrity="$(pin "['integrity']")"
check() {
  python3 - "$vendor" <<'PY'
import hashlib, json, sys
from pathlib import Path
vendor = Path(sys.argv[1])
files = json.loads((vendor / "PIN.json").read_text())["files"]
bad = [f for f, h in files.items() if hashlib.sha256((vendor / f).read_bytes()).hexdigest() != h]
print("vendored files match PIN.json" if not bad else f"differ from PIN.json: {bad}")
sys.exit(1 if bad else 0)
PY
}
if [[ "${1:-}" == "--check" ]]; then check; exit; fi
tmp="$(mktemp -d)"; trap 'rm -rf "$tmp"' EXIT
[[ "$(npm view "$name@$version" dist.integrity)" == "$integrity" ]] \
  || { echo "the registry's integrity for $name@$version differs from PIN.json" >&2; exit 1; }
(cd "$tmp" && npm pack --silent "$name@$version" >/dev/null)
got="sha512-$(openssl dgst -sha512 -binary "$tmp/$name-$version.tgz" | base64 -w0)"
[[ "$got" == "$integrity" ]] || { echo "tarball integrity $got != $integrity" >&2; exit 1; }
tar -xzf "$tmp/$name-$version.tgz" -C "$tmp"
cp "$tmp/package/dist/uPlot.iife.min.js" "$tmp/package/dist/uPlot.min.css" "$vendor/"
cp "$tmp/package/LICENSE" "$vendor/LICENSE.uPlot"
echo "fetched $name@$version ($integrity) into $vendor"
check
