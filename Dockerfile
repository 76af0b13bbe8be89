# opportune-server in a container (deploy/README.md has the commands). The build stage
# installs only what compiling the server and the CLI needs (`install-deps.sh
# --build`: apt and the compiler, no npm) and builds only those two binaries (`make
# build-server`). The runtime stage is Debian slim with the shared libraries they load
# (tests/deploy/runtime_packages_test.sh checks the list against ldd and dpkg), runs as
# user 10001 with a read-only root file system in mind: the only state is the volume
# /var/lib/opportune (the SQLite store). Health: the standard gRPC health protocol
# (`opportune health`). SIGTERM drains (the server's --drain-seconds).

# The packages in a stage of their own: it stays cached while only the sources change,
# and can be kept as a named image (`--target build-deps`, deploy/README.md) when the
# build stages a build leaves behind are pruned.
FROM debian:12 AS build-deps
WORKDIR /src
COPY scripts/install-deps.sh scripts/
RUN bash scripts/install-deps.sh --build

FROM build-deps AS build
COPY . .
RUN make build-server \
 && strip build/server/opportune-server build/tools/opportune/opportune

FROM debian:12-slim
RUN apt-get update \
 && apt-get install -y --no-install-recommends ca-certificates libabsl20220623 \
      libc-ares2 libfmt9 libgrpc++1.51 libgrpc29 libhiredis0.14 libprotobuf32 libre2-9 \
      libspdlog1.10 libsqlite3-0 libssl3 liblzma5 \
 && rm -rf /var/lib/apt/lists/* /var/cache/apt/* /var/log/apt /var/log/dpkg.log \
 && useradd --system --uid 10001 --home-dir /var/lib/opportune --create-home opportune
COPY --from=build /src/build/server/opportune-server /src/build/tools/opportune/opportune \
     /usr/local/bin/
COPY --from=build /src/examples /usr/share/opportune/examples
USER opportune
WORKDIR /var/lib/opportune
VOLUME /var/lib/opportune
EXPOSE 50051 9464
ENV OPPORTUNE_LISTEN=0.0.0.0:50051 \
    OPPORTUNE_METRICS_LISTEN=0.0.0.0:9464 \
    OPPORTUNE_STORE=sqlite:/var/lib/opportune/sessions.db
HEALTHCHECK --interval=10s --timeout=3s --start-period=5s \
  CMD ["opportune", "health", "--server", "127.0.0.1:50051"]
STOPSIGNAL SIGTERM
ENTRYPOINT ["opportune-server"]
