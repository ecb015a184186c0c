# drivecoach scaled out: two replicas behind nginx, sharing one PostgreSQL
# index and one S3-compatible recording store (MinIO here; any S3 service
# does). README, "Several replicas", explains each part.
#
#   docker compose -f deploy/compose.yaml up --build
#   open http://localhost:8080
#
# Set real secrets (POSTGRES_PASSWORD, MINIO_ROOT_PASSWORD, the tokens in
# deploy/replica.toml) before this leaves one machine.

x-replica: &replica
  build: ..
  image: drivecoach
  depends_on:
    postgres: { condition: service_healthy }
    bucket: { condition: service_completed_successfully }
  environment:
    AWS_ENDPOINT_URL: http://minio:9000
    AWS_ALLOW_HTTP: "true"
    AWS_REGION: us-east-1
    AWS_ACCESS_KEY_ID: drivecoach
    AWS_SECRET_ACCESS_KEY: change-me-minio
  restart: unless-stopped

services:
  postgres:
    image: postgres:16
    environment:
      POSTGRES_USER: drivecoach
      POSTGRES_PASSWORD: change-me-postgres
      POSTGRES_DB: drivecoach
    volumes: [ "pgdata:/var/lib/postgresql/data" ]
    healthcheck:
      test: [ "CMD", "pg_isready", "-U", "drivecoach" ]
      interval: 2s
      retries: 30

  minio:
    image: minio/minio
    command: server /data
    environment:
      MINIO_ROOT_USER: drivecoach
      MINIO_ROOT_PASSWORD: change-me-minio
    volumes: [ "recordings:/data" ]

  # Creates the bucket once, then exits.
  bucket:
    image: minio/mc
    depends_on: [ minio ]
    entrypoint: >
      sh -c "until mc alias set s3 http://minio:9000 drivecoach change-me-minio; do sleep 1; done;
             mc mb --ignore-existing s3/drivecoach"

  replica-a:
    <<: *replica
    command: >
      drivecoach serve --addr 0.0.0.0:8080 --data-dir sessions
        --model models/expert.onnx --web-dir web/dist --config /etc/drivecoach/replica.toml
        --index postgres://drivecoach:change-me-postgres@postgres:5432/drivecoach
        --store s3://drivecoach/recordings
        --replica a --advertise http://replica-a:8080
    volumes:
      - "spool-a:/srv/drivecoach/sessions"
      - "./replica.toml:/etc/drivecoach/replica.toml:ro"

  replica-b:
    <<: *replica
    command: >
      drivecoach serve --addr 0.0.0.0:8080 --data-dir sessions
        --model models/expert.onnx --web-dir web/dist --config /etc/drivecoach/replica.toml
        --index postgres://drivecoach:change-me-postgres@postgres:5432/drivecoach
        --store s3://drivecoach/recordings
        --replica b --advertise http://replica-b:8080
    volumes:
      - "spool-b:/srv/drivecoach/sessions"
      - "./replica.toml:/etc/drivecoach/replica.toml:ro"

  proxy:
    image: nginx:1-bookworm
    depends_on: [ replica-a, replica-b ]
    ports: [ "8080:8080" ]
    volumes: [ "./nginx.conf:/etc/nginx/nginx.conf:ro" ]

volumes:
  pgdata:
  recordings:
  spool-a:
  spool-b:
