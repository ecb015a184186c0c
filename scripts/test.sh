#!/usr/bin/env bash
# The test command of README.md: sets up what the tests need (Python venv)
# and runs every default suite. Slow suites (long benchmarks, soak, load)
# are separate: see README, "Benchmarks".
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
.venv/bin/pip install -q --disable-pip-version-check -r models/train/requirements.txt
if [ -f tests/python/requirements.txt ]; then
  .venv/bin/pip install -q --disable-pip-version-check -r tests/python/requirements.txt
fi

echo "== format and lints"
cargo fmt --all -- --check
cargo clippy --release --all-targets -- -D warnings

echo "== Rust tests"
cargo build --release
cargo test --release

echo "== the index suite on PostgreSQL (a throwaway cluster: Debian's pg_virtualenv)"
pg_virtualenv cargo test --release --test index -- --ignored

echo "== web app: npm ci, generated types up to date, type check, unit tests, build"
export DRIVECOACH_BIN="$PWD/target/release/drivecoach"
(
  cd web
  npm ci --no-audit --no-fund
  npm run check:types
  npm run typecheck
  npm test
  npm run build
)

echo "== browser end-to-end tests (real server, Debian Chromium; screenshots in out/e2e/)"
(cd web && npm run e2e)

echo "== black-box tests against the binary (Python mcap reader, onnxruntime; PostgreSQL in a throwaway cluster; S3 in moto_server)"
export DRIVECOACH_BIN="$PWD/target/release/drivecoach"
pg_virtualenv .venv/bin/python -m pytest -q tests/python

echo "== training pipeline tests"
(cd models/train && ../../.venv/bin/python -m pytest -q tests)
