# Single-node Lucent: `docker compose -p lucent -f deploy/compose.yaml up`, then http://127.0.0.1:8080/
# Same service as deploy/run.sh (same flags; the host differs only because a container must listen on its
# own interface — the port is published on the host's loopback). The scale-out issue adds redis + workers.
# Valid for Compose v2 and for Debian's docker-compose 1.29, which rejects a top-level `name:`: the project
# name comes from `-p NAME` or COMPOSE_PROJECT_NAME (else the folder name, "deploy").
# Run end to end by deploy/container-test.sh (podman + docker-compose 1.29).
services:
  lucentd:
    build:
      context: ..
      dockerfile: deploy/Dockerfile
    image: lucent:latest
    command: ["--host", "0.0.0.0", "--port", "8080", "--data", "/data", "--assets", "/opt/lucent/scenes"]
    ports:
      - "127.0.0.1:8080:8080"
    volumes:
      - lucent-data:/data
    healthcheck:
      test: ["CMD", "curl", "-fsS", "http://127.0.0.1:8080/healthz"]
      interval: 10s
      timeout: 2s
      retries: 3
      start_period: 5s
    restart: unless-stopped
    stop_signal: SIGTERM
    stop_grace_period: 30s
  # --- Scale-out (issue 9, docs/scale-out.md): `docker compose -f deploy/compose.yaml --profile scale up`
  # adds Redis, one API (host port 8081) and 3 workers; the image's entrypoint is lucentd. The same
  # topology as deploy/cluster.sh, whose command lines these are (tests/redis/compose_cluster_test.py
  # checks that they agree).
  redis:
    profiles: ["scale"]
    image: redis:7.0-bookworm
    command: ["redis-server", "--bind", "0.0.0.0", "--port", "6379", "--protected-mode", "no", "--save", "", "--appendonly", "yes", "--appendfsync", "always", "--dir", "/data"]
    volumes:
      - redis-data:/data
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 2s
      retries: 12
    restart: unless-stopped

  # The API keeps the jobs' blobs (PUT /v1/blobs) in its own --data; the workers fetch them from it over
  # HTTP (--api-url), so no volume carries assets.
  api:
    profiles: ["scale"]
    image: lucent:latest
    command: ["--role", "api", "--queue", "redis://redis:6379?spool=/spool", "--host", "0.0.0.0", "--port", "8080", "--data", "/data", "--assets", "/opt/lucent/scenes"]
    ports:
      - "127.0.0.1:8081:8080"
    volumes:
      - lucent-api-data:/data
      - lucent-spool:/spool
    depends_on:
      redis:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "curl", "-fsS", "http://127.0.0.1:8080/healthz"]
      interval: 10s
      timeout: 3s
      retries: 5
    restart: unless-stopped

  worker:
    profiles: ["scale"]
    image: lucent:latest
    command: ["--role", "worker", "--queue", "redis://redis:6379?spool=/spool", "--workers", "1", "--threads", "0", "--data", "/data", "--api-url", "http://api:8080"]
    # Each worker's /data is its own (the image's VOLUME: an anonymous volume per container): its cache of
    # the jobs' blobs, fetched from the API. Tiled jobs (docs/scale-out.md): every worker reads and writes
    # the tiles' films in /spool, the one volume they share (films, not assets).
    volumes:
      - lucent-spool:/spool
    deploy:
      replicas: 3
    depends_on:
      redis:
        condition: service_healthy
    # A worker serves no HTTP: it is healthy while its process runs (PID 1 of the container); a crash
    # restarts it and its claimed range is taken over by another worker after the visibility timeout.
    healthcheck:
      test: ["CMD-SHELL", "kill -0 1"]
      interval: 10s
      timeout: 3s
      retries: 3
    restart: unless-stopped

volumes:
  lucent-data: {}
  redis-data: {}
  lucent-api-data: {}
  lucent-spool: {}
