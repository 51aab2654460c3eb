#!/usr/bin/env bash
# podman with what this host needs, for `make image` and `make image-test`:
#   - runc instead of crun where the cgroups are a v1/v2 hybrid (crun refuses to run);
#   - ulimits no higher than this host allows (podman's defaults, as root, ask for more
#     than a VM or a container may grant, and the runtime fails with EPERM).
#   docker/podman.sh run|create|build ARGS...   (any other command passes straight through)
set -euo pipefail
global=()
if grep -qs "cgroup2 /sys/fs/cgroup/unified" /proc/mounts && command -v runc >/dev/null; then
    global+=(--runtime runc)
fi
cap() { local v; v=$1; if [ "$v" = unlimited ] || [ "$v" -gt 16384 ]; then v=16384; fi; echo "$v"; }
nofile=$(cap "$(ulimit -Hn)")
nproc=$(cap "$(ulimit -Hu)")
cmd=$1
shift
case "$cmd" in
    run | create | build)
        exec podman "${global[@]}" "$cmd" --ulimit "nofile=$nofile:$nofile" \
            --ulimit "nproc=$nproc:$nproc" "$@" ;;
    *) exec podman "${global[@]}" "$cmd" "$@" ;;
esac
