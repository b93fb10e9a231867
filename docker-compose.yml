# Deployment: `docker compose up -d` → portal and API on http://localhost:8000
# (CI and the local demo do not use Docker; see README.md.)
name: simt

x-simt-env: &simt-env
  SIMT_DATABASE_URL: postgresql+psycopg://simt:${POSTGRES_PASSWORD:-simt}@db:5432/simt
  SIMT_BROKER_URL: redis://redis:6379/0
  SIMT_DATA_DIR: /data
  SIMT_KEEP_VIDEO: ${SIMT_KEEP_VIDEO:-false}

services:
  db:
    image: postgis/postgis:15-3.4
    environment:
      POSTGRES_USER: simt
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:-simt}
      POSTGRES_DB: simt
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U simt -d simt"]
      interval: 5s
      timeout: 3s
      retries: 20
    restart: unless-stopped

  redis:
    image: redis:7-alpine
    command: ["redis-server", "--appendonly", "yes"]
    volumes:
      - redisdata:/data
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 20
    restart: unless-stopped

  migrate:
    build: .
    image: simt:latest
    environment: *simt-env
    command: ["simt", "db", "upgrade"]
    depends_on:
      db:
        condition: service_healthy
    restart: "no"

  api:
    image: simt:latest
    environment: *simt-env
    command: ["simt", "serve", "--host", "0.0.0.0", "--port", "8000"]
    ports:
      - "8000:8000"
    volumes:
      - uploads:/data
    depends_on:
      migrate:
        condition: service_completed_successfully
      redis:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request,sys; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/api/v1/health').status != 200)"]
      interval: 10s
      timeout: 5s
      retries: 10
    restart: unless-stopped

  worker:
    image: simt:latest
    environment: *simt-env
    command: ["simt", "worker", "--concurrency", "1"]
    volumes:
      - uploads:/data
    depends_on:
      migrate:
        condition: service_completed_successfully
      redis:
        condition: service_healthy
    healthcheck:
      test: ["CMD-SHELL", "celery -A jobs.celery_app inspect ping -d simt@$$HOSTNAME --timeout 5 || exit 1"]
      interval: 30s
      timeout: 15s
      retries: 5
    restart: unless-stopped

  # The portal is built into the image and served by the API at "/"; this service serves the
  # same build on its own port for setups that put a CDN/proxy in front of the static files.
  frontend:
    image: simt:latest
    command: ["python", "-m", "http.server", "8080", "--directory", "/app/frontend/dist"]
    ports:
      - "8080:8080"
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8080/')"]
      interval: 30s
      timeout: 5s
      retries: 5
    restart: unless-stopped

volumes:
  pgdata:
  redisdata:
  uploads:
