#!/usr/bin/env bash
# Idempotent set-up of a Debian 12 machine for SIMT: system packages, services, .venv, frontend build.
#   scripts/setup.sh          what the demo needs
#   scripts/setup.sh --test   plus what the tests need (Chromium, ffmpeg)
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
WITH_TEST=0
[ "${1:-}" = "--test" ] && WITH_TEST=1
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
say() { printf '==> %s\n' "$*"; }

# ---- system packages (Debian's) -------------------------------------------------------------
pkgs=(postgresql-15 postgresql-15-postgis-3 redis-server)
[ "$WITH_TEST" = 1 ] && pkgs+=(chromium ffmpeg)
missing=()
for p in "${pkgs[@]}"; do dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p"); done
if [ ${#missing[@]} -gt 0 ]; then
  say "apt-get install ${missing[*]}"
  $SUDO apt-get update -q
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

# ---- services: the machine's PostgreSQL 15 and Redis (started if not running) ----------------
if ! pg_isready -q -h 127.0.0.1 -p 5432; then
  say "starting PostgreSQL 15"
  if ! pg_lsclusters -h 2>/dev/null | grep -q '^15 *main'; then $SUDO pg_createcluster 15 main; fi
  $SUDO pg_ctlcluster --skip-systemctl-redirect 15 main start || $SUDO pg_ctlcluster 15 main start
  for _ in $(seq 50); do pg_isready -q -h 127.0.0.1 -p 5432 && break; sleep 0.2; done
fi
if ! redis-cli -h 127.0.0.1 -p 6379 ping >/dev/null 2>&1; then
  say "starting Redis"
  $SUDO mkdir -p /var/lib/redis /var/log/redis
  $SUDO redis-server --daemonize yes --bind 127.0.0.1 --port 6379 --save "" --appendonly no \
    --dir /var/lib/redis --logfile /var/log/redis/simt.log
fi

# ---- Python 3.11 virtual environment at .venv -------------------------------------------------
PY=${PYTHON:-$(command -v python3.11 || command -v python3)}
"$PY" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' || { echo "SIMT needs Python 3.11 (found $("$PY" -V))" >&2; exit 1; }
if [ ! -x .venv/bin/python ]; then
  say "creating .venv"
  "$PY" -m venv .venv || { $SUDO apt-get install -y -q python3.11-venv && "$PY" -m venv .venv; }
fi
stamp=".venv/.simt-installed"
want=$(sha256sum pyproject.toml | cut -d' ' -f1)
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  say "installing Python packages into .venv"
  .venv/bin/python -m pip install -q -U pip
  .venv/bin/python -m pip install -q -e '.[dev]'
  echo "$want" > "$stamp"
fi
# byte-compile our own modules: with PYTHONDONTWRITEBYTECODE set (as on the CI machines) Python
# would otherwise compile them on every start of `simt` (~50 ms of each `simt process`)
.venv/bin/python -m compileall -q workers backend > /dev/null || true

# ---- frontend: npm ci + vite build ------------------------------------------------------------
command -v node >/dev/null || { echo "Node.js >= 20.19 is needed for the frontend build" >&2; exit 1; }
node -e 'const [a,b]=process.versions.node.split(".").map(Number); process.exit(a>20||(a===20&&b>=19)?0:1)' \
  || { echo "Node.js >= 20.19 is needed (found $(node -v))" >&2; exit 1; }
cd frontend
lock=$(sha256sum package-lock.json | cut -d' ' -f1)
if [ "$(cat node_modules/.simt-installed 2>/dev/null)" != "$lock" ]; then
  say "npm ci (frontend)"
  npm ci --no-audit --no-fund --loglevel=error
  echo "$lock" > node_modules/.simt-installed
fi
src=$(find src index.html vite.config.ts package-lock.json -type f -print0 2>/dev/null | sort -z | xargs -0 sha256sum | sha256sum | cut -d' ' -f1)
if [ "$(cat dist/.simt-built 2>/dev/null)" != "$src" ]; then
  say "building the portal (vite)"
  npm run build --silent
  echo "$src" > dist/.simt-built
fi
cd "$ROOT"
say "set-up done"
