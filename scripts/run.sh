#!/usr/bin/env bash
# The README's run command: installs the web app's npm packages (from the
# lock file), builds the web app and the server, then serves both with the
# shipped model and the default course (the paper-style slalom).
#
#   bash scripts/run.sh                 # http://127.0.0.1:8080/
#   DRIVECOACH_ADDR=0.0.0.0:8080 bash scripts/run.sh --config drivecoach.toml
#
# Environment: DRIVECOACH_ADDR (listen address), DRIVECOACH_DATA_DIR
# (session store, default sessions/). Extra arguments go to `drivecoach serve`.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

ADDR="${DRIVECOACH_ADDR:-127.0.0.1:8080}"
DATA_DIR="${DRIVECOACH_DATA_DIR:-sessions}"

echo "== web app: npm ci, build"
(cd web && npm ci --no-audit --no-fund && npm run build)

echo "== server: cargo build --release"
cargo build --release

mkdir -p "$DATA_DIR"
echo
echo "drivecoach: open http://${ADDR}/ in a browser (Ctrl-C stops the server)"
echo
exec target/release/drivecoach serve \
  --addr "$ADDR" \
  --data-dir "$DATA_DIR" \
  --model models/expert.onnx \
  --web-dir web/dist \
  "$@"
