# The skyisles image: both binaries, `skyisles` (coordinator/) and `skyisles-worker`
# (worker/), and the experiment definitions, on a slim Debian. Built from the
# repository's root (the context; .dockerignore keeps target/ out of it):
#
#   docker build -f deploy/container/Dockerfile -t skyisles .
#   docker run --rm --shm-size=256m -v "$PWD/results:/results" skyisles \
#       experiment /opt/skyisles/experiments/all.toml --out /results/quick
#
# `skyisles run` and the `hybrid`/`islands` methods keep their islands' messages in
# shared memory (/dev/shm): Docker's default of 64 MB is enough for a few islands;
# give --shm-size for more.

ARG RUST_VERSION=1.95
ARG DEBIAN=bookworm

FROM rust:${RUST_VERSION}-slim-${DEBIAN} AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked -p skyisles -p skyisles-worker \
 && install -D -m 0755 target/release/skyisles target/release/skyisles-worker -t /out/bin

FROM debian:${DEBIAN}-slim
COPY --from=build /out/bin/ /usr/local/bin/
COPY deploy/experiments/ /opt/skyisles/experiments/
RUN useradd --uid 1000 --user-group --create-home skyisles && mkdir -p /results && chown skyisles:skyisles /results
USER skyisles
WORKDIR /results
ENTRYPOINT ["skyisles"]
CMD ["--help"]
