#!/usr/bin/env bash
# Make the local Debian base image (debootstrap --variant=minbase + podman import) unless it
# already exists, so `make image` builds here without Docker Hub. The image is cached under
# its tag: delete it (`podman rmi localhost/droneroute-base:bookworm`) to make it again.
#
#   docker/base.sh [IMAGE]      (DEBIAN_MIRROR overrides the archive this machine's apt uses)
set -euo pipefail

IMAGE=${1:-${BASE_IMAGE:-localhost/droneroute-base:bookworm}}
# The archive this machine's apt is set up with (deb822 sources): no mirror is named here.
host_mirror() {
    awk '/^URIs:/ {uri=$2} /^Suites:/ && / bookworm( |$)/ {print uri; exit}' \
        /etc/apt/sources.list.d/*.sources 2>/dev/null
}
MIRROR=${DEBIAN_MIRROR:-$(host_mirror)}
if [ -z "$MIRROR" ]; then
    echo "base: no Debian archive in /etc/apt/sources.list.d/*.sources; set DEBIAN_MIRROR" >&2
    exit 1
fi
SUITE=bookworm

if podman image exists "$IMAGE"; then
    echo "base: $IMAGE exists (cached; podman rmi it to rebuild)" >&2
    exit 0
fi
for tool in debootstrap podman; do
    command -v "$tool" >/dev/null || { echo "base: $tool is missing (apt-get install $tool)" >&2; exit 1; }
done

root=$(mktemp -d /var/tmp/droneroute-base.XXXXXX)
trap 'rm -rf "$root"' EXIT
echo "base: debootstrap --variant=minbase $SUITE from $MIRROR (a few minutes)" >&2
debootstrap --variant=minbase "$SUITE" "$root" "$MIRROR" >"$root.log" 2>&1 || {
    tail -n 20 "$root.log" >&2
    rm -f "$root.log"
    exit 1
}
rm -f "$root.log"
# The archive's updates and security suites too, as the official images have them: the
# same apt sources as this machine's, or the mirror alone where it has none to copy.
if ls /etc/apt/sources.list.d/debian.sources >/dev/null 2>&1 && [ -z "${DEBIAN_MIRROR:-}" ]; then
    cp /etc/apt/sources.list.d/debian.sources "$root/etc/apt/sources.list.d/debian.sources"
    rm -f "$root/etc/apt/sources.list"
else
    cat >"$root/etc/apt/sources.list" <<SOURCES
deb $MIRROR $SUITE main
deb $MIRROR $SUITE-updates main
SOURCES
fi
rm -rf "$root"/var/cache/apt/archives/*.deb "$root"/var/lib/apt/lists/* \
    "$root"/usr/share/doc/* "$root"/usr/share/man/* "$root"/usr/share/locale/*
tar -C "$root" --numeric-owner -c . |
    podman import --change 'CMD ["/bin/bash"]' --change 'ENV LANG=C.UTF-8' - "$IMAGE" >/dev/null
echo "base: made $IMAGE" >&2
