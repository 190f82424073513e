# idmatd: multi-stage build on Debian bookworm. Both stages install their packages with the
# project's own scripts/install-deps.sh, so the lists here can never drift from `make run`'s.
#   docker build -f docker/Dockerfile -t idmatd .
FROM debian:bookworm AS build
COPY scripts/install-deps.sh /src/scripts/install-deps.sh
RUN /src/scripts/install-deps.sh --build && rm -rf /var/lib/apt/lists/*
COPY . /src
WORKDIR /src
RUN cmake -S . -B /build -DCMAKE_BUILD_TYPE=Release -DIDMAT_WERROR=ON -DIDMAT_TESTS=OFF \
 && cmake --build /build -j"$(nproc)" --target idmatd

FROM debian:bookworm-slim
COPY scripts/install-deps.sh /usr/local/lib/idmatd/install-deps.sh
RUN /usr/local/lib/idmatd/install-deps.sh --runtime \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --system --uid 10001 --home-dir /data --shell /usr/sbin/nologin idmatd \
 && mkdir -p /data && chown idmatd:idmatd /data
COPY --from=build /build/server/idmatd /usr/local/bin/idmatd
USER idmatd
VOLUME /data
ENV IDMATD_LISTEN=0.0.0.0 IDMATD_PORT=8080 IDMATD_DATA_DIR=/data IDMATD_LOG_FORMAT=json
EXPOSE 8080
HEALTHCHECK --interval=30s --timeout=5s --start-period=10s --retries=3 \
  CMD ["/usr/local/bin/idmatd", "healthcheck"]
STOPSIGNAL SIGTERM
ENTRYPOINT ["/usr/local/bin/idmatd"]
CMD ["serve"]
