# docker compose -f docker/compose.yaml up
services:
  singulate:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    ports:
      - "127.0.0.1:7447:7447"   # Zenoh; publish on loopback of the host only
    # The 500 Hz plant thread runs on SCHED_FIFO (plant.rt_priority); a container needs
    # the capability, or the daemon warns and runs it on the normal scheduler.
    cap_add:
      - SYS_NICE
    ulimits:
      rtprio: 99
    restart: unless-stopped
    stop_signal: SIGTERM
    stop_grace_period: 5s
