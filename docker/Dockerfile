# syntax=docker/dockerfile:1
# OneLamp API image. Build from the repository root:
#   docker build -f docker/Dockerfile -t onelamp .
# Two stages: "build" makes the wheel from the sources; "runtime" installs that wheel (not an
# editable checkout) with only the `server` extra, pinned by the lock, so the image holds no
# sources, compilers, simulator or plotting libraries (tests/test_docker.py checks it).

FROM python:3.11-slim AS build
ENV PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1
WORKDIR /src
COPY pyproject.toml README.md constraints.txt ./
COPY server ./server
COPY client ./client
COPY migrations ./migrations
# The lock travels with the wheel, so the runtime stage takes nothing from the context.
RUN pip wheel --no-deps --wheel-dir /wheels . && cp constraints.txt /wheels/

FROM python:3.11-slim AS runtime
ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    ONELAMP_DATA_DIR=/data \
    ONELAMP_PRINT_ADMIN_KEY=false
RUN groupadd --gid 10001 onelamp \
    && useradd --create-home --uid 10001 --gid 10001 onelamp \
    && mkdir -p /data && chown 10001:10001 /data
# constraints.txt is the lock (scripts/refresh-lock.sh): the image runs what CI tested. The
# wheel carries the migrations as data files (pyproject's [tool.setuptools.data-files]).
# Mounted, not copied: neither the wheel nor the lock stays in a layer.
WORKDIR /install
RUN --mount=type=bind,from=build,source=/wheels,target=/install \
    pip install -c constraints.txt "$(find . -name 'onelamp-*.whl')[server]"

# Numeric, so Kubernetes' runAsNonRoot can verify it without the image's /etc/passwd.
USER 10001:10001
WORKDIR /home/onelamp
VOLUME ["/data"]
EXPOSE 8000
# Liveness, not readiness: /healthz stays 200 through a database outage (the workers answer
# from what they last validated), so a PostgreSQL restart does not mark every replica
# unhealthy and get them restarted together. /readyz (asks the database) is for a load
# balancer that should route around a replica that cannot reach it.
HEALTHCHECK --interval=10s --timeout=3s --start-period=30s --retries=3 \
    CMD ["python", "-c", "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=2).status != 200)"]
# A generated admin key is written to /data/admin-key and not printed (ONELAMP_PRINT_ADMIN_KEY
# above): container logs are collected and kept. `docker exec <c> onelamp admin-key` shows it.
# The same command the README starts the service with: it migrates (under an advisory lock,
# so replicas can start together), optionally seeds the demo building, then serves.
ENTRYPOINT ["onelamp", "serve"]
CMD ["--host", "0.0.0.0", "--port", "8000"]
