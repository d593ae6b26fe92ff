# PostgreSQL, Redis, N stateless API replicas and nginx in front of them. From docker/:
#   POSTGRES_PASSWORD=... ONELAMP_ADMIN_KEY=... ONELAMP_DEVICE_ID_KEY=... docker compose up -d --scale api=3
# (or put them in docker/.env, which compose reads; never commit it). Passwords are required
# variables: compose refuses to start without them instead of falling back to a known one.
# The password is part of a URL: use URL-safe characters (e.g. `openssl rand -hex 24`).
name: onelamp

services:
  db:
    image: postgres:15
    restart: unless-stopped
    environment:
      POSTGRES_USER: onelamp
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD (see docs/architecture.md#deployment)}
      POSTGRES_DB: onelamp
    volumes:
      - pgdata:/var/lib/postgresql/data
    networks: [backend]
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U onelamp -d onelamp"]
      interval: 5s
      timeout: 3s
      retries: 10

  # Rate-limit buckets shared by every replica (nothing is kept on disk).
  redis:
    image: redis:7-alpine
    restart: unless-stopped
    command: ["redis-server", "--save", "", "--appendonly", "no"]
    networks: [backend]
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 10

  api:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    restart: unless-stopped
    # Client addresses (for the limit on failed authentication) come from the proxy's
    # X-Forwarded-For. No fixed subnet is needed to trust only the proxy: the api port is not
    # published, and on the "edge" network nothing but the proxy sends it requests, so any
    # private address there is the proxy (Docker assigns the networks from these ranges).
    command: ["--host", "0.0.0.0", "--port", "8000", "--proxy-headers",
              "--forwarded-allow-ips", "10.0.0.0/8,172.16.0.0/12,192.168.0.0/16"]
    environment:
      ONELAMP_DATABASE_URL: postgresql+psycopg://onelamp:${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD}@db:5432/onelamp
      ONELAMP_ADMIN_KEY: ${ONELAMP_ADMIN_KEY:?set ONELAMP_ADMIN_KEY (see docs/architecture.md#deployment)}
      # Keys the fix log's device pseudonyms: every replica must hash a device id alike.
      ONELAMP_DEVICE_ID_KEY: ${ONELAMP_DEVICE_ID_KEY:?set ONELAMP_DEVICE_ID_KEY (see docs/architecture.md#deployment)}
      ONELAMP_SEED_DEMO: "false"
      ONELAMP_REDIS_URL: redis://redis:6379/0
    # Migrations run at start under an advisory lock; a replica starts once both are up.
    depends_on:
      db:
        condition: service_healthy
      redis:
        condition: service_healthy
    expose:
      - "8000"
    networks: [backend, edge]
    # The image's HEALTHCHECK probes /healthz (liveness), which stays healthy through a
    # database outage; nginx retries another replica when one fails (proxy_next_upstream).
    deploy:
      replicas: 2

  proxy:
    image: nginx:1.27-alpine
    restart: unless-stopped
    volumes:
      - ./nginx.conf:/etc/nginx/conf.d/default.conf:ro
    ports:
      - "${PROXY_PORT:-8000}:8000"
    networks: [edge]
    depends_on:
      api:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "wget", "-q", "-O", "/dev/null", "http://127.0.0.1:8000/healthz"]
      interval: 10s
      timeout: 3s
      retries: 3

networks:
  # The database and Redis are reachable from the api replicas only, not from the proxy.
  backend: {}
  edge: {}

volumes:
  pgdata:
