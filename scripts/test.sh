#!/usr/bin/env bash
# Every test CI runs: lint and types, the Python suite (real PostGIS, Redis, Celery workers and
# headless Chromium, started by the fixtures), and the frontend's checks and unit tests.
set -uo pipefail
cd "$(dirname "$0")/.."
fail=0
step() { printf '\n==> %s\n' "$*"; }

step "ruff"
.venv/bin/ruff check . || fail=1
step "mypy"
.venv/bin/mypy || fail=1

step "frontend: lint, typecheck, vitest"
(cd frontend && npm run --silent lint && npm run --silent typecheck && npm test --silent) || fail=1

step "pytest"
.venv/bin/python -m pytest "$@"
rc=$?
if [ $rc -eq 5 ]; then
  echo "pytest collected no tests (exit 5): treating as a failure of the test set-up" >&2
  rc=1
fi
[ $rc -ne 0 ] && fail=1

if [ $fail -ne 0 ]; then
  echo "SOME CHECKS FAILED" >&2
  exit 1
fi
echo "all checks passed"
