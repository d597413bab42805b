#!/usr/bin/env bash
# onnxruntime for the ONNX tests and benchmark: the npm package
# onnxruntime-node (MIT; its Linux x64 binary ships inside), into
# data/node/node_modules. ONNXRUNTIME_NODE_INSTALL=skip: its postinstall would
# try to download CUDA libraries. Idempotent.
set -euo pipefail
cd "$(dirname "$0")/.."
version=1.31.1
dest=data/node
[ -f "$dest/node_modules/onnxruntime-node/package.json" ] &&
  grep -q "\"version\": \"$version\"" "$dest/node_modules/onnxruntime-node/package.json" && exit 0
command -v npm >/dev/null || { echo "fetch_onnxruntime: npm is missing (Node.js 20 ships it)" >&2; exit 1; }
mkdir -p "$dest"
ONNXRUNTIME_NODE_INSTALL=skip npm install --silent --no-audit --no-fund --prefix "$dest" "onnxruntime-node@$version" >/dev/null 2>&1
echo "fetch_onnxruntime: onnxruntime-node $version in $dest"
