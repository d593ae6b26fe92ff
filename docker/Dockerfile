# OneLamp API image. Build from the repository root:
#   docker build -f docker/Dockerfile -t onelamp .
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    ONELAMP_DATA_DIR=/data

RUN useradd --create-home --uid 10001 onelamp \
    && mkdir -p /app /data && chown onelamp:onelamp /data

WORKDIR /app
COPY pyproject.toml README.md constraints.txt ./
COPY server ./server
COPY client ./client
COPY migrations ./migrations
# constraints.txt is the lock (scripts/refresh-lock.sh): the image runs what CI tested.
RUN pip install --no-compile -c constraints.txt -e '.[server]'

USER onelamp
EXPOSE 8000
HEALTHCHECK --interval=10s --timeout=3s --retries=3 \
    CMD python -c "import urllib.request,sys; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:8000/readyz', timeout=2).status == 200 else 1)"
# The same command the README starts the service with: it migrates (under an advisory lock,
# so replicas can start together), optionally seeds the demo building, then serves.
ENTRYPOINT ["onelamp", "serve"]
CMD ["--host", "0.0.0.0", "--port", "8000"]
