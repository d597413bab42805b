#!/usr/bin/env bash
# The viewer's JavaScript for `fxr view`: three.js and its GLTFLoader (npm
# three, MIT) bundled with view/page/viewer.js by esbuild (npm, MIT) into one
# classic script, data/viewer/viewer.js, which `fxr view` copies beside each
# page, so the page opens from file:// offline (browsers refuse ES modules and
# fetch() there). Idempotent: rebuilds only when the source or versions change.
set -euo pipefail
cd "$(dirname "$0")/.."
three=0.187.0 esbuild=0.28.2
dest=data/viewer
stamp="three $three esbuild $esbuild $(sha256sum view/page/viewer.js | cut -c1-16)"
[ -f "$dest/viewer.js" ] && [ "$(cat "$dest/stamp" 2>/dev/null)" = "$stamp" ] && exit 0
command -v npm >/dev/null || { echo "fetch_viewer: npm is missing (Node.js 20 ships it)" >&2; exit 1; }
mkdir -p "$dest"
if [ ! -f "$dest/node_modules/three/package.json" ] || ! grep -q "\"version\": \"$three\"" "$dest/node_modules/three/package.json" ||
   [ ! -x "$dest/node_modules/.bin/esbuild" ]; then
  # npm's output goes to a log; a failed install (an npm stopped half-way
  # leaves node_modules it cannot finish) is retried once from scratch, then
  # named with npm's own last error line.
  log=$(mktemp)
  install() { npm install --no-audit --no-fund --prefix "$dest" "three@$three" "esbuild@$esbuild" >"$log" 2>&1; }
  if ! install; then
    rm -rf "$dest/node_modules" "$dest/package.json" "$dest/package-lock.json"
    if ! install; then
      echo "fetch_viewer: npm install of three@$three and esbuild@$esbuild failed: $(grep -m1 -i 'err' "$log" || tail -n1 "$log")" >&2
      rm -f "$log"
      exit 1
    fi
  fi
  rm -f "$log"
fi
NODE_PATH=$PWD/$dest/node_modules "$dest/node_modules/.bin/esbuild" view/page/viewer.js --bundle --format=iife \
  --minify --legal-comments=eof --log-level=warning --outfile="$dest/viewer.js.tmp"
mv "$dest/viewer.js.tmp" "$dest/viewer.js"
echo "$stamp" > "$dest/stamp"
echo "fetch_viewer: three $three + GLTFLoader bundled into $dest/viewer.js ($(du -k "$dest/viewer.js" | cut -f1) KB)"
