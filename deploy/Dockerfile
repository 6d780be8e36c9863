# Lucent single-node service: lucentd with the embedded queue (SQLite + images under /data).
#   docker build -f deploy/Dockerfile -t lucent .
#   docker compose -f deploy/compose.yaml up
# Stage 1 builds with the same Debian packages as a developer machine (deploy/deps.sh, minimal set);
# stage 2 is a slim runtime with only the shared libraries lucentd links.
FROM debian:bookworm AS build
WORKDIR /src
COPY deploy/deps.sh deploy/deps.sh
RUN apt-get update -qq && LUCENT_DEPS=minimal bash deploy/deps.sh && rm -rf /var/lib/apt/lists/*
COPY . .
RUN cmake -S . -B /build -G Ninja -DCMAKE_BUILD_TYPE=Release -DLUCENT_TESTS=OFF -DLUCENT_BENCH=OFF \
 && cmake --build /build --target lucentd lucent

FROM debian:bookworm-slim AS runtime
RUN apt-get update -qq \
 && apt-get install -y -qq --no-install-recommends libembree3-3 libopenimageio2.4 libcpp-httplib0.11 \
      libsqlite3-0 libtbb12 libtinyobjloader2rc10 libhiredis0.14 curl ca-certificates \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --system --home /data --shell /usr/sbin/nologin lucent \
 && mkdir -p /data && chown lucent /data
COPY --from=build /build/bin/lucentd /build/bin/lucent /usr/local/bin/
COPY scenes /opt/lucent/scenes
USER lucent
VOLUME /data
EXPOSE 8080
HEALTHCHECK --interval=10s --timeout=2s --retries=3 CMD curl -fsS http://127.0.0.1:8080/healthz || exit 1
ENTRYPOINT ["/usr/local/bin/lucentd"]
# In a container the service listens on every interface of its own network namespace; compose publishes
# it on the host's loopback only.
CMD ["--host", "0.0.0.0", "--port", "8080", "--data", "/data", "--assets", "/opt/lucent/scenes"]
