# One image for the API and the worker (the API process never imports OpenCV; the image has it
# for the worker). The portal is built in a Node stage and served by the API.
FROM node:20-bookworm-slim AS frontend
WORKDIR /src/frontend
COPY frontend/package.json frontend/package-lock.json ./
RUN npm ci --no-audit --no-fund
COPY frontend/ ./
RUN npm run build

FROM python:3.11-slim-bookworm
ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_DISABLE_PIP_VERSION_CHECK=1
WORKDIR /app
COPY pyproject.toml README.md alembic.ini ./
COPY backend/ backend/
COPY workers/ workers/
COPY migrations/ migrations/
RUN pip install --no-cache-dir -e .
COPY --from=frontend /src/frontend/dist /app/frontend/dist
ENV SIMT_FRONTEND_DIST=/app/frontend/dist SIMT_DATA_DIR=/data
VOLUME ["/data"]
EXPOSE 8000
CMD ["simt", "serve", "--host", "0.0.0.0", "--port", "8000"]
