# docker compose -f docker/compose.yaml up
services:
  singulate:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    ports:
      - "127.0.0.1:7447:7447"   # Zenoh; publish on loopback of the host only
    restart: unless-stopped
    stop_signal: SIGTERM
    stop_grace_period: 5s
