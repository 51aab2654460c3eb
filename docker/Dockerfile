# droneroute HTTP service.
#
# Installs exactly as `make install` does (a .venv with `pip install -e '.[test]'`), which
# is what CI (.ci/run → make test) exercises, so the image runs the code the tests ran.
# Build from the repository root:
#     docker build -f docker/Dockerfile -t droneroute .
FROM python:3.11-slim-bookworm

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

RUN apt-get update \
    && apt-get install -y --no-install-recommends make \
    && rm -rf /var/lib/apt/lists/* \
    && useradd --create-home --uid 10001 droneroute

WORKDIR /app
# `pip install -e` needs the packages in place, so the sources come before the install.
COPY pyproject.toml Makefile README.md ./
COPY energy ./energy
COPY routing ./routing
COPY app ./app
# The bound's numba kernels are compiled at build time: the cache beside the sources is
# then read (not written) by the service's user, and no first plan pays for the compile.
RUN make install PYTHON=python3 \
    && .venv/bin/python -c "from routing.bounds.colgen import compile_kernels; compile_kernels()" \
    && mkdir -p /app/data \
    && chown -R droneroute:droneroute /app/data

USER droneroute
ENV PATH="/app/.venv/bin:${PATH}" \
    DRONEROUTE_DATABASE_URL="sqlite:////app/data/droneroute.db"
EXPOSE 8000
VOLUME ["/app/data"]

HEALTHCHECK --interval=15s --timeout=5s --start-period=20s --retries=3 \
    CMD ["python", "-c", "import urllib.request, sys; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=4).status == 200 else 1)"]

# 0.0.0.0 inside the container only; publish the port as narrowly as you need.
CMD ["droneroute", "serve", "--host", "0.0.0.0", "--port", "8000"]
