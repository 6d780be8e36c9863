# Lucent image: lucentd (the entrypoint) and the lucent CLI.
#   docker build -f deploy/Dockerfile -t lucent .          (or: podman build --format docker ...)
#   docker compose -f deploy/compose.yaml up               (docs: README "docker compose")
# Stage 1 builds the two binaries with the same Debian packages as a developer machine (deploy/deps.sh,
# minimal set); the compiler cache lives in a build cache mount, so a rebuild after a source change
# recompiles only what changed. Stage 2 is bookworm-slim with exactly the Debian packages that own the
# shared libraries the binaries load (deploy/runtime-packages.sh: ldd + dpkg -S in stage 1, which fails
# on a missing library); the build fails if a library is still missing or a binary does not start.
FROM debian:bookworm AS build
WORKDIR /src
# Downloaded .deb files stay in a build cache shared with the runtime stage (whose packages are a subset
# of these), so each is fetched once; Debian's docker-clean hook, which deletes them, is set aside meanwhile.
# dpkg skips its per-file fsync while the image is built (a crash fails the build anyway).
COPY deploy/deps.sh deploy/deps.sh
RUN --mount=type=cache,target=/var/cache/apt,id=lucent-apt,sharing=locked \
    mv /etc/apt/apt.conf.d/docker-clean /tmp/ 2>/dev/null || true; \
    echo force-unsafe-io > /etc/dpkg/dpkg.cfg.d/lucent-build-unsafe-io \
 && apt-get update -qq && LUCENT_DEPS=minimal bash deploy/deps.sh && rm -rf /var/lib/apt/lists/* \
 && { mv /tmp/docker-clean /etc/apt/apt.conf.d/ 2>/dev/null || true; }
COPY . .
# The build tree is /src/build like a checkout's build/, so that with CCACHE_BASEDIR the compile commands
# are those of a developer build. The compiler cache is a build cache mount, or, with
# `--build-arg CCACHE_DIR=/host-ccache -v HOST_CACHE:/host-ccache` (podman; deploy/container-test.sh
# does this), the host's own ccache, shared.
ARG CCACHE_DIR=/root/.cache/ccache
# ccache keys on LANG, LC_ALL, LC_CTYPE and LC_MESSAGES (they change the compiler's messages), so the
# image's compiles hit the host's cache only with the host's values: container-test.sh passes them as
# HOST_LOCALE ("LANG=C.UTF-8 ..."; only the variables the host has set).
ARG HOST_LOCALE=""
RUN --mount=type=cache,target=/root/.cache/ccache,id=lucent-ccache \
    export CCACHE_DIR CCACHE_BASEDIR=/src CCACHE_STATSLOG=/tmp/ccache-stats \
 && if [ -n "$HOST_LOCALE" ]; then export $HOST_LOCALE; fi \
 && cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DLUCENT_TESTS=OFF -DLUCENT_BENCH=OFF >/dev/null \
 && cmake --build build --target lucentd lucent \
 && { ccache --show-log-stats -v | grep -E '^ *(Hits|Misses|Direct|Preprocessed)' || true; }
RUN bash deploy/runtime-packages.sh build/bin/lucentd build/bin/lucent > build/runtime-packages \
 && echo "runtime packages: $(wc -l < build/runtime-packages)"

FROM debian:bookworm-slim AS runtime
COPY --from=build /src/build/runtime-packages /tmp/runtime-packages
RUN --mount=type=cache,target=/var/cache/apt,id=lucent-apt,sharing=locked \
    mv /etc/apt/apt.conf.d/docker-clean /tmp/ 2>/dev/null || true; \
    echo force-unsafe-io > /etc/dpkg/dpkg.cfg.d/lucent-build-unsafe-io \
 && apt-get update -qq \
 && xargs -a /tmp/runtime-packages apt-get install -y -qq --no-install-recommends curl >/dev/null \
 && rm -rf /var/lib/apt/lists/* /tmp/runtime-packages /etc/dpkg/dpkg.cfg.d/lucent-build-unsafe-io \
 && { mv /tmp/docker-clean /etc/apt/apt.conf.d/ 2>/dev/null || true; } \
 && useradd --system --home /data --shell /usr/sbin/nologin lucent \
 && mkdir -p /data && chown lucent /data
COPY --from=build /src/build/bin/lucentd /src/build/bin/lucent /usr/local/bin/
RUN if ldd /usr/local/bin/lucentd /usr/local/bin/lucent | grep 'not found'; then exit 1; fi \
 && lucentd --help >/dev/null && lucent --help >/dev/null
COPY scenes /opt/lucent/scenes
USER lucent
VOLUME /data
EXPOSE 8080
HEALTHCHECK --interval=10s --timeout=2s --retries=3 CMD curl -fsS http://127.0.0.1:8080/healthz || exit 1
ENTRYPOINT ["/usr/local/bin/lucentd"]
# In a container the service listens on every interface of its own network namespace; compose publishes
# it on the host's loopback only.
CMD ["--host", "0.0.0.0", "--port", "8080", "--data", "/data", "--assets", "/opt/lucent/scenes"]
