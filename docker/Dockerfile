# droneroute HTTP service: runtime dependencies only, from a wheel, as a non-root user.
#
#     docker build -f docker/Dockerfile -t droneroute .             # python:3.11-slim base
#     make image                                                    # podman, local Debian base
#
# BASE is any Debian-like image with apt: python:3.11-slim-bookworm by default, or here the
# debootstrap base `make image` makes (docker/base.sh), which gets Debian's python3.
#
# Behind an HTTPS proxy with its own CA, give pip the CA bundle and (optionally) a pip
# config as build secrets; they are mounted for the one RUN that installs, never stored
# in a layer:
#     docker build --secret id=ca,src=/etc/ssl/certs/ca-certificates.crt \
#                  --secret id=pipconf,src=$HOME/.config/pip/pip.conf -f docker/Dockerfile .
ARG BASE=python:3.11-slim-bookworm

# -- build: a wheel of droneroute, installed with its runtime dependencies into a venv ------
FROM ${BASE} AS build
ENV PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PIP_ROOT_USER_ACTION=ignore \
    DEBIAN_FRONTEND=noninteractive
# python:3.11-slim brings Python; a bare Debian base gets Debian's python3 (3.11 on bookworm).
# binutils (strip) serves this stage only.
RUN python=; \
    if ! python3 -c "import ensurepip, venv" 2>/dev/null; then \
        python="python3 python3-venv ca-certificates"; \
    fi; \
    apt-get update \
    && apt-get install -y --no-install-recommends binutils $python \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY pyproject.toml README.md ./
COPY energy ./energy
COPY routing ./routing
COPY app ./app
COPY examples ./examples
COPY docker/prune.py ./docker/prune.py
RUN --mount=type=secret,id=ca --mount=type=secret,id=pipconf \
    if [ -s /run/secrets/ca ]; then export PIP_CERT=/run/secrets/ca SSL_CERT_FILE=/run/secrets/ca; fi; \
    if [ -s /run/secrets/pipconf ]; then export PIP_CONFIG_FILE=/run/secrets/pipconf; fi; \
    set -e; \
    python3 -m venv /opt/droneroute; \
    /opt/droneroute/bin/pip wheel --no-deps --wheel-dir /tmp/wheels .; \
    /opt/droneroute/bin/pip install /tmp/wheels/droneroute-*.whl; \
    # The maps extra is not installed (the service never draws), but pyvrp requires
    # matplotlib for its plotting module, which nothing here imports: it and what it
    # brings leave (~90 MB; docker/prune.py below proves the service runs without).
    /opt/droneroute/bin/python -m pip uninstall -y -q matplotlib fonttools pillow \
        kiwisolver contourpy cycler pyparsing; \
    # The runtime needs no installer: pip and setuptools leave the venv.
    /opt/droneroute/bin/python -m pip uninstall -y -q setuptools wheel pip 2>/dev/null || true; \
    rm -rf /tmp/wheels; \
    # Dead weight at run time (~145 MB): the dependencies' own test suites, type stubs,
    # and C/Cython sources and headers.
    site=$(/opt/droneroute/bin/python -c "import sysconfig; print(sysconfig.get_paths()['purelib'])"); \
    find "$site" -depth -mindepth 2 -type d -name tests -exec rm -rf {} +; \
    find "$site" -type f \( -name "*.pyi" -o -name "*.pxd" -o -name "*.pyx" -o -name "*.c" \
        -o -name "*.cpp" -o -name "*.h" -o -name "*.hpp" -o -name "*.a" \) -delete; \
    # Symbol tables of the extension modules (~50 MB; libllvmlite and uvloop most). Not
    # the vendored libraries in *.libs/: auditwheel's patchelf edits leave them unloadable
    # once stripped ("ELF load command address/offset not page-aligned").
    find "$site" -type f -name "*.so*" -not -path "*.libs/*" -exec strip --strip-unneeded {} +; \
    # Bytecode of modules the service never imports (most of ~100 MB), then a run of what
    # the service does on the pruned tree (docker/prune.py): the build fails if it breaks.
    NUMBA_CACHE_DIR=/tmp/numba-prune /opt/droneroute/bin/python docker/prune.py "$site" examples; \
    rm -rf /tmp/numba-prune

# -- runtime ----------------------------------------------------------------------------------
FROM ${BASE}
ENV DEBIAN_FRONTEND=noninteractive
RUN if ! command -v python3 >/dev/null; then \
        apt-get update \
        && apt-get install -y --no-install-recommends python3 \
        && rm -rf /var/lib/apt/lists/* /var/cache/apt/*; \
    fi \
    && useradd --system --create-home --uid 10001 droneroute \
    && mkdir -p /var/lib/droneroute /var/cache/droneroute/numba \
    && chown -R droneroute:droneroute /var/lib/droneroute /var/cache/droneroute
COPY --from=build /opt/droneroute /opt/droneroute

ENV PATH="/opt/droneroute/bin:${PATH}" \
    PYTHONUNBUFFERED=1 \
    NUMBA_CACHE_DIR=/var/cache/droneroute/numba \
    DRONEROUTE_DATABASE_URL="sqlite:////var/lib/droneroute/droneroute.db"
USER droneroute
# Routing's numba kernels (the bound's pricing, the exact subset DP) are compiled now, by
# the user the service runs as, into a cache that user owns: numba ignores a cache its user
# cannot write (a root-built one was never used, and every container recompiled for a
# minute). Workers load it in about a second.
RUN python -c "from routing.kernels import compile_kernels; compile_kernels()" \
    && test -n "$(ls -A /var/cache/droneroute/numba)"

WORKDIR /var/lib/droneroute
EXPOSE 8000
VOLUME ["/var/lib/droneroute"]
# Healthy = ready to serve plans (/readyz: database, warm workers). The start period
# covers a fresh container's warm-up (imports and cached kernels, seconds) with room for a
# loaded host.
HEALTHCHECK --interval=10s --timeout=5s --start-period=30s --retries=3 \
    CMD ["python", "-c", "import sys, urllib.request as u; sys.exit(0 if u.urlopen('http://127.0.0.1:8000/readyz', timeout=4).status == 200 else 1)"]

# 0.0.0.0 inside the container only; publish the port as narrowly as you need.
CMD ["droneroute", "serve", "--host", "0.0.0.0", "--port", "8000"]
