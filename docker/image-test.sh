#!/usr/bin/env bash
# `make image-test`: start the built image and check it as an operator would, then the
# stack (API + PostgreSQL + a job worker) and a plan job stored in PostgreSQL.
#
# 1. The image alone: runs as a non-root user without test tools, pip or make; /healthz,
#    /readyz, an optimum, a synchronous plan, a plan job, and its own HEALTHCHECK.
# 2. The stack, as docker/compose.yaml describes it, with plain `podman run`s on the host
#    network (podman-compose 1.x ignores `condition: service_healthy`, and a bridge with
#    DNS is not available everywhere): the API and the worker start *before* the database,
#    so they must wait for it (db_startup_retry_s); then a plan job must succeed.
#
#   IMAGE, PG_IMAGE   the images of `make image`;  READY_TIMEOUT_S (default 300)
set -euo pipefail
cd "$(dirname "$0")/.."

IMAGE=${IMAGE:-localhost/droneroute:latest}
PG_IMAGE=${PG_IMAGE:-localhost/droneroute-postgres:latest}
READY_TIMEOUT_S=${READY_TIMEOUT_S:-300}
PODMAN=docker/podman.sh
TAG=droneroute-it-$$
CONTAINERS=()

say() { echo "image-test: $*" >&2; }
cleanup() {
    for c in "${CONTAINERS[@]}"; do podman rm -f -t 5 "$c" >/dev/null 2>&1 || true; done
}
trap cleanup EXIT
fail() {
    say "FAIL: $*"
    for c in "${CONTAINERS[@]}"; do
        echo "---- logs of $c" >&2
        podman logs --tail 30 "$c" >&2 2>&1 || true
    done
    exit 1
}
free_port() {
    python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}
field() {  # field NAME: a top-level field of the JSON document on stdin
    python3 -c 'import json, sys; v = json.load(sys.stdin).get(sys.argv[1]); print("" if v is None else v)' "$1"
}
start() {  # start NAME ARGS...: podman run -d, remembered for clean-up
    local name=$1
    shift
    CONTAINERS+=("$name")
    $PODMAN run -d --name "$name" "$@" >/dev/null || fail "could not start $name"
}
wait_ready() {  # wait_ready URL CONTAINER...: /readyz 200, while the containers run
    local url=$1
    shift
    local ends=$((SECONDS + READY_TIMEOUT_S))
    while [ "$(curl -s -o /dev/null -w '%{http_code}' "$url/readyz" || true)" != 200 ]; do
        for c in "$@"; do
            [ "$(podman inspect -f '{{.State.Running}}' "$c" 2>/dev/null)" = true ] ||
                fail "$c stopped before $url/readyz turned 200"
        done
        [ "$SECONDS" -lt "$ends" ] || fail "$url/readyz not 200 within ${READY_TIMEOUT_S} s"
        sleep 0.5
    done
}
post() {  # post URL FILE|-: the JSON answer; fails on any status but 200/202
    curl -sS -f -H 'Content-Type: application/json' --data-binary "@$2" "$1"
}
plan_job() {  # plan_job URL: submit examples/plan_davis.json as a job, wait for success
    local url=$1 id status body
    body=$(python3 -c 'import json; print(json.dumps({"kind": "plan", "request": json.load(open("examples/plan_davis.json"))}))')
    id=$(echo "$body" | post "$url/v1/jobs" - | field id) || fail "POST /v1/jobs failed"
    local ends=$((SECONDS + READY_TIMEOUT_S))
    while :; do
        status=$(curl -sS -f "$url/v1/jobs/$id" | field status) || fail "GET /v1/jobs/$id failed"
        case "$status" in
            succeeded) return 0 ;;
            failed | cancelled) fail "plan job $id $status: $(curl -sS "$url/v1/jobs/$id")" ;;
        esac
        [ "$SECONDS" -lt "$ends" ] || fail "plan job $id still $status after ${READY_TIMEOUT_S} s"
        sleep 0.5
    done
}

podman image exists "$IMAGE" || fail "no image $IMAGE: run make image"
podman image exists "$PG_IMAGE" || fail "no image $PG_IMAGE: run make image"

# -- 1. the image alone ----------------------------------------------------------------------
say "image $IMAGE: $(podman image inspect -f '{{.Size}}' "$IMAGE" | awk '{printf "%.0f MB", $1 / 1e6}')"
uid=$($PODMAN run --rm "$IMAGE" id -u)
[ "$uid" != 0 ] || fail "the image runs as root"
$PODMAN run --rm "$IMAGE" sh -c '! python -c "import pytest" 2>/dev/null && ! python -c "import hypothesis" 2>/dev/null && ! command -v pip && ! python -m pip --version >/dev/null 2>&1 && ! command -v make' >/dev/null ||
    fail "test tools, pip or make are in the image"
say "runs as uid $uid; no pytest, hypothesis, pip or make inside"

port=$(free_port)
start "$TAG-api" --health-interval=disable -p "127.0.0.1:$port:8000" "$IMAGE"
url="http://127.0.0.1:$port"
wait_ready "$url" "$TAG-api"
say "/readyz 200"
[ "$(curl -s -o /dev/null -w '%{http_code}' "$url/healthz")" = 200 ] || fail "/healthz not 200"
c=$(post "$url/v1/energy/optimum" examples/optimum.json | field c_j_per_m_per_kg) || fail "optimum failed"
python3 -c "import sys; sys.exit(0 if float(sys.argv[1]) > 0 else 1)" "$c" || fail "optimum C = $c"
status=$(post "$url/v1/routes/plan" examples/plan_davis.json | field status) || fail "plan failed"
case "$status" in optimal | feasible) ;; *) fail "synchronous plan status $status" ;; esac
say "/healthz 200, optimum C = $c J/(m·kg), synchronous plan $status"
plan_job "$url"
say "plan job succeeded (SQLite in the container)"
podman healthcheck run "$TAG-api" >/dev/null 2>&1 || fail "the image's HEALTHCHECK fails on a ready container"
say "HEALTHCHECK passes"
podman rm -f -t 5 "$TAG-api" >/dev/null

# -- 2. the stack: API + worker + PostgreSQL, the database last ---------------------------------
pg_port=$(free_port)
api_port=$(free_port)
db_url="postgresql://droneroute:droneroute@127.0.0.1:$pg_port/droneroute"
start "$TAG-stack-api" --network host -e "DRONEROUTE_DATABASE_URL=$db_url" \
    -e DRONEROUTE_RUN_WORKERS=false -e DRONEROUTE_PLAN_WORKERS=1 \
    "$IMAGE" droneroute serve --host 127.0.0.1 --port "$api_port"
start "$TAG-stack-worker" --network host -e "DRONEROUTE_DATABASE_URL=$db_url" \
    "$IMAGE" droneroute worker --workers 1
start "$TAG-stack-db" --network host -e POSTGRES_USER=droneroute \
    -e POSTGRES_PASSWORD=droneroute -e POSTGRES_DB=droneroute \
    "$PG_IMAGE" -c listen_addresses=127.0.0.1 -c "port=$pg_port"
url="http://127.0.0.1:$api_port"
wait_ready "$url" "$TAG-stack-api" "$TAG-stack-worker" "$TAG-stack-db"
say "stack ready (the API and the worker waited for PostgreSQL)"
plan_job "$url"
say "plan job succeeded on PostgreSQL, run by the worker container"
say "PASS"
