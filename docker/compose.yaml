# docker compose -f docker/compose.yaml up --build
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
volumes:
  idmatd-data:
