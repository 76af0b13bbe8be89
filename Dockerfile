# opportune-server in a container: built with the same dependency script and commands
# as the README (`scripts/install-deps.sh`, `make build`), run as a non-root user, with
# a health check through the standard gRPC health protocol (`opportune health`).
# No container engine runs on the development machines: every step here is one that
# `make test` exercises (the dependency script, the build, the health probe).

FROM debian:12 AS build
WORKDIR /src
COPY . .
RUN bash scripts/install-deps.sh && make build

FROM debian:12-slim
# The shared libraries the two binaries load (tests/deploy/runtime_packages_test.sh
# checks the list against ldd and dpkg on the build).
RUN apt-get update \
 && apt-get install -y --no-install-recommends ca-certificates libabsl20220623 \
      libc-ares2 libfmt9 libgrpc++1.51 libgrpc29 libhiredis0.14 libprotobuf32 libre2-9 \
      libspdlog1.10 libsqlite3-0 libssl3 liblzma5 \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --system --uid 10001 --home-dir /var/lib/opportune --create-home opportune
COPY --from=build /src/build/server/opportune-server /src/build/tools/opportune/opportune \
     /usr/local/bin/
COPY --from=build /src/examples /usr/share/opportune/examples
USER opportune
WORKDIR /var/lib/opportune
EXPOSE 50051 9464
ENV OPPORTUNE_LISTEN=0.0.0.0:50051 \
    OPPORTUNE_METRICS_LISTEN=0.0.0.0:9464 \
    OPPORTUNE_STORE=sqlite:/var/lib/opportune/sessions.db
HEALTHCHECK --interval=10s --timeout=3s --start-period=5s \
  CMD ["opportune", "health", "--server", "127.0.0.1:50051"]
STOPSIGNAL SIGTERM
ENTRYPOINT ["opportune-server"]
