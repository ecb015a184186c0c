# drivecoach: web app build, Rust release build, slim runtime with the
# model, the courses and the built web app.
#
#   docker build -t drivecoach .
#   docker run -p 8080:8080 -v drivecoach-sessions:/srv/drivecoach/sessions \
#     -v $PWD/server.toml:/etc/drivecoach/server.toml:ro \
#     drivecoach drivecoach serve --addr 0.0.0.0:8080 --config /etc/drivecoach/server.toml
#
# Without --config every caller is the local instructor: only for a single
# machine. Anything reachable by others needs a config with tokens
# (see docs/protocol.md, "Auth and roles").

FROM node:20-bookworm-slim AS web
WORKDIR /src/web
COPY web/package.json web/package-lock.json ./
RUN npm ci
COPY web/ ./
RUN npm run build

FROM rust:1-bookworm AS rust
WORKDIR /src
COPY Cargo.toml Cargo.lock ./
# Code generation settings (x86-64-v3, see README, Benchmarks).
COPY .cargo ./.cargo
COPY server ./server
COPY courses ./courses
# The manifest names this test target; cargo needs the file to exist.
COPY tests/model.rs ./tests/model.rs
RUN cargo build --release --locked --bin drivecoach

FROM debian:bookworm-slim
RUN useradd --system --create-home --home-dir /srv/drivecoach drivecoach
WORKDIR /srv/drivecoach
COPY --from=rust /src/target/release/drivecoach /usr/local/bin/drivecoach
COPY models/expert.onnx models/README.md ./models/
COPY courses ./courses
COPY --from=web /src/web/dist ./web/dist
RUN mkdir sessions && chown drivecoach:drivecoach sessions
USER drivecoach
EXPOSE 8080
VOLUME ["/srv/drivecoach/sessions"]
CMD ["drivecoach", "serve", "--addr", "0.0.0.0:8080", "--data-dir", "sessions", "--model", "models/expert.onnx", "--web-dir", "web/dist"]
