# One node on SQLite (the default):
#   docker compose -f docker/compose.yaml up --build
# Two stateless nodes on PostgreSQL + S3 behind a load balancer (profile scale; README,
# "Scale-out: PostgreSQL + S3"), on 127.0.0.1:8081:
#   export IDMATD_PG_PASSWORD=... IDMATD_S3_ACCESS_KEY=... IDMATD_S3_SECRET_KEY=...
#   docker compose -f docker/compose.yaml --profile scale up --build lb
# The secrets come from the environment (or an .env file beside this one), never from here.
# They are not marked required (${VAR:?}): compose would then refuse the single node too. Left
# empty, postgres and minio-init refuse to start, and so no node starts.

# What both nodes share: the image, the store's settings, the credentials.
x-idmatd-node: &node
  build:
    context: ..
    dockerfile: docker/Dockerfile
  image: idmatd:local
  profiles: [scale]
  environment:
    IDMATD_LOG_FORMAT: json
    # no password in the URL: libpq takes it from PGPASSWORD
    IDMATD_DATABASE: postgres://idmatd@postgres:5432/idmatd
    PGPASSWORD: ${IDMATD_PG_PASSWORD:-}
    IDMATD_BLOBS: s3://idmatd?endpoint=http://minio:9000&region=us-east-1
    IDMATD_S3_ACCESS_KEY: ${IDMATD_S3_ACCESS_KEY:-}
    IDMATD_S3_SECRET_KEY: ${IDMATD_S3_SECRET_KEY:-}
    IDMATD_BLOB_CACHE: 1G # the S3 objects each node keeps in /data
    # every connection comes from the load balancer: the per-client limit is its job
    IDMATD_MAX_CONNECTIONS_PER_IP: "1024"
  stop_grace_period: 40s # more than --shutdown-timeout (30 s): requests in flight finish
  restart: unless-stopped

services:
  idmatd:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    ports:
      - "127.0.0.1:8080:8080"
    volumes:
      - idmatd-data:/data
    environment:
      IDMATD_LOG_FORMAT: json
    stop_grace_period: 40s   # more than --shutdown-timeout (30 s): requests in flight finish
    restart: unless-stopped

  # ---- profile scale ------------------------------------------------------------------------
  postgres:
    image: postgres:15-bookworm
    profiles: [scale]
    environment:
      POSTGRES_USER: idmatd
      POSTGRES_DB: idmatd
      POSTGRES_PASSWORD: ${IDMATD_PG_PASSWORD:-} # empty: the image refuses to initialise
    volumes:
      - pg-data:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "idmatd", "-d", "idmatd"]
      interval: 5s
      timeout: 5s
      retries: 12
    restart: unless-stopped

  # Any S3-compatible store will do; MinIO for a self-contained set-up.
  minio:
    image: minio/minio:latest
    profiles: [scale]
    command: ["server", "/data", "--console-address", ":9001"]
    environment:
      MINIO_ROOT_USER: ${IDMATD_S3_ACCESS_KEY:-}
      MINIO_ROOT_PASSWORD: ${IDMATD_S3_SECRET_KEY:-}
    volumes:
      - s3-data:/data
    healthcheck:
      test: ["CMD", "mc", "ready", "local"]
      interval: 5s
      timeout: 5s
      retries: 12
    restart: unless-stopped

  # Creates the bucket once, with versioning on (what the backups of this set-up rely on).
  minio-init:
    image: minio/mc:latest
    profiles: [scale]
    depends_on:
      minio:
        condition: service_healthy
    environment:
      S3_KEY: ${IDMATD_S3_ACCESS_KEY:-}
      S3_SECRET: ${IDMATD_S3_SECRET_KEY:-}
    entrypoint: ["/bin/sh", "-c"]
    command:
      - >-
        { [ -n "$$S3_KEY" ] && [ -n "$$S3_SECRET" ]; } ||
        { echo "set IDMATD_S3_ACCESS_KEY and IDMATD_S3_SECRET_KEY" >&2; exit 1; };
        mc alias set store http://minio:9000 "$$S3_KEY" "$$S3_SECRET" &&
        mc mb --ignore-existing store/idmatd &&
        mc version enable store/idmatd
    restart: "no"

  # The first node migrates the schema and, on a new database, writes the initial admin token
  # into its /data/admin.token; the second starts once the first answers.
  idmatd-a:
    <<: *node
    volumes:
      - idmatd-a-data:/data
    depends_on:
      postgres:
        condition: service_healthy
      minio-init:
        condition: service_completed_successfully

  idmatd-b:
    <<: *node
    volumes:
      - idmatd-b-data:/data
    depends_on:
      idmatd-a:
        condition: service_healthy

  # Round robin over the nodes that pass GET /healthz; no sticky sessions (docker/haproxy.cfg).
  lb:
    image: haproxy:2.8
    profiles: [scale]
    ports:
      - "127.0.0.1:8081:8080"
    volumes:
      - ./haproxy.cfg:/usr/local/etc/haproxy/haproxy.cfg:ro
    depends_on:
      idmatd-a:
        condition: service_healthy
      idmatd-b:
        condition: service_healthy
    restart: unless-stopped

volumes:
  idmatd-data:
  idmatd-a-data:
  idmatd-b-data:
  pg-data:
  s3-data:
