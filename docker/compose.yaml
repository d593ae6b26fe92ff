# PostgreSQL plus N stateless API replicas:  docker compose -f docker/compose.yaml up --scale api=3
name: onelamp

services:
  db:
    image: postgres:15
    environment:
      POSTGRES_USER: onelamp
      POSTGRES_PASSWORD: onelamp
      POSTGRES_DB: onelamp
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U onelamp -d onelamp"]
      interval: 5s
      timeout: 3s
      retries: 10

  # Rate-limit buckets shared by every replica (nothing is kept on disk).
  redis:
    image: redis:7-alpine
    command: ["redis-server", "--save", "", "--appendonly", "no"]

  api:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    # Client addresses (for the limit on failed authentication) come from the proxy's
    # X-Forwarded-For, trusted only from this project's network; the api is not published.
    command: ["--host", "0.0.0.0", "--port", "8000",
              "--proxy-headers", "--forwarded-allow-ips", "172.28.0.0/16"]
    environment:
      ONELAMP_DATABASE_URL: postgresql+psycopg://onelamp:onelamp@db:5432/onelamp
      ONELAMP_ADMIN_KEY: ${ONELAMP_ADMIN_KEY:?set ONELAMP_ADMIN_KEY}
      ONELAMP_SEED_DEMO: "false"
      ONELAMP_REDIS_URL: redis://redis:6379/0
    depends_on:
      db:
        condition: service_healthy
      redis:
        condition: service_started
    expose:
      - "8000"
    deploy:
      replicas: 2

  proxy:
    image: nginx:1.27-alpine
    volumes:
      - ./nginx.conf:/etc/nginx/conf.d/default.conf:ro
    ports:
      - "8000:8000"
    depends_on:
      - api

networks:
  default:
    ipam:
      config:
        - subnet: 172.28.0.0/16

volumes:
  pgdata:
