#!/usr/bin/env bash
# `make image`: build the droneroute image and its PostgreSQL image with podman (Debian's
# packages), on a local Debian base made by docker/base.sh when BASE is that local image.
#
#   BASE        base image (default localhost/droneroute-base:bookworm, made if missing;
#               python:3.11-slim-bookworm works too where a registry is reachable)
#   IMAGE       tag of the service image (default localhost/droneroute:latest)
#   PG_IMAGE    tag of the database image (default localhost/droneroute-postgres:latest)
#   BUILD_CA    CA bundle for pip behind an HTTPS proxy, a build secret (default the
#               system bundle, /etc/ssl/certs/ca-certificates.crt, when present)
#   BUILD_PIP_CONF  a pip config file (index, proxy), a build secret; default none
set -euo pipefail
cd "$(dirname "$0")/.."

BASE=${BASE:-localhost/droneroute-base:bookworm}
IMAGE=${IMAGE:-localhost/droneroute:latest}
PG_IMAGE=${PG_IMAGE:-localhost/droneroute-postgres:latest}
BUILD_CA=${BUILD_CA-/etc/ssl/certs/ca-certificates.crt}
BUILD_PIP_CONF=${BUILD_PIP_CONF:-}

if ! command -v podman >/dev/null || ! command -v debootstrap >/dev/null \
    || ! command -v runc >/dev/null; then
    if [ "$(id -u)" != 0 ]; then
        echo "image: podman and debootstrap are missing; as root: apt-get install podman buildah debootstrap" >&2
        exit 1
    fi
    echo "image: installing podman, buildah and debootstrap from Debian's packages" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq >/dev/null
    apt-get install -y -qq --no-install-recommends podman buildah debootstrap uidmap \
        slirp4netns fuse-overlayfs netavark aardvark-dns containernetworking-plugins crun runc >/dev/null
fi

case "$BASE" in
    localhost/droneroute-base*) docker/base.sh "$BASE" ;;
esac

secrets=()
if [ -n "$BUILD_CA" ] && [ -s "$BUILD_CA" ]; then
    secrets+=(--secret "id=ca,src=$BUILD_CA")
fi
if [ -n "$BUILD_PIP_CONF" ]; then
    secrets+=(--secret "id=pipconf,src=$BUILD_PIP_CONF")
fi

# --format docker keeps the HEALTHCHECK (OCI images have none); the host network spares
# the build a bridge it does not need.
echo "image: building $IMAGE on $BASE" >&2
docker/podman.sh build --format docker --network host --build-arg "BASE=$BASE" "${secrets[@]}" \
    -f docker/Dockerfile -t "$IMAGE" .
echo "image: building $PG_IMAGE on $BASE" >&2
docker/podman.sh build --format docker --network host --build-arg "BASE=$BASE" \
    -f docker/postgres.Dockerfile -t "$PG_IMAGE" .
podman image ls --format '{{.Repository}}:{{.Tag}} {{.Size}}' | grep -E "droneroute(-postgres)?:" >&2
