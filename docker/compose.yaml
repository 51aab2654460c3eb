# droneroute with PostgreSQL: an API replica and a separate job-worker service.
#
#     docker compose -f docker/compose.yaml up --build
#
# The API only answers HTTP (DRONEROUTE_RUN_WORKERS=false) and stores jobs; the `worker`
# service claims and solves them. Scale workers with `--scale worker=3`: claims are atomic
# in the database, and a worker that dies has its jobs picked up again once its lease
# (DRONEROUTE_JOB_LEASE_S) runs out.
#
# The API serves, not ready, until the database answers; the worker retries it for
# DRONEROUTE_DB_STARTUP_RETRY_S (60 s) at start-up, so the stack also comes up where `condition: service_healthy` is ignored
# (podman-compose 1.x). `make image-test` runs the same three containers with plain
# `podman run`s (docker/image-test.sh).
name: droneroute

x-env: &env
  DRONEROUTE_DATABASE_URL: postgresql://droneroute:droneroute@db:5432/droneroute
  DRONEROUTE_API_KEYS: ${DRONEROUTE_API_KEYS:-}
  DRONEROUTE_LOG_LEVEL: INFO

services:
  db:
    # Debian's PostgreSQL on the same base as the service (no Docker Hub pull): `make image`
    # builds it too. BASE: python:3.11-slim-bookworm by default, or the local Debian base.
    build:
      context: ..
      dockerfile: docker/postgres.Dockerfile
      args:
        BASE: ${BASE:-python:3.11-slim-bookworm}
    image: localhost/droneroute-postgres:latest
    environment:
      POSTGRES_USER: droneroute
      POSTGRES_PASSWORD: droneroute
      POSTGRES_DB: droneroute
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -h 127.0.0.1 -U droneroute -d droneroute"]
      interval: 5s
      timeout: 3s
      retries: 20

  api:
    build:
      context: ..
      dockerfile: docker/Dockerfile
      args:
        BASE: ${BASE:-python:3.11-slim-bookworm}
    image: localhost/droneroute:latest
    environment:
      <<: *env
      DRONEROUTE_RUN_WORKERS: "false"
      DRONEROUTE_PLAN_WORKERS: "2"
    ports:
      - "127.0.0.1:8000:8000"
    depends_on:
      db:
        condition: service_healthy
    restart: unless-stopped

  worker:
    image: localhost/droneroute:latest
    command: ["droneroute", "worker", "--workers", "2"]
    environment:
      <<: *env
    depends_on:
      db:
        condition: service_healthy
      api:
        condition: service_started
    healthcheck:
      disable: true
    restart: unless-stopped
    stop_grace_period: 30s

volumes:
  pgdata:
