# From the repository root:
#   docker compose -f docker/compose.yaml up --build
# starts the daemon (the live view on http://127.0.0.1:8765 for Foxglove or Lichtblick:
# "Foxglove WebSocket", ws://127.0.0.1:8765) and, once the daemon answers, the Python example
# client (examples/python/client.py), which sets a goal, perturbs a box, prints 20 states
# and exits. Run it again with  docker compose -f docker/compose.yaml run --rm client
services:
  singulate:
    build:
      context: ..
      dockerfile: docker/Dockerfile
      target: runtime
    image: singulate:latest
    command: ["singulate", "run", "--listen", "tcp/0.0.0.0:7447", "--viewer", "0.0.0.0:8765"]
    ports:
      - "127.0.0.1:7447:7447"   # Zenoh; publish on loopback of the host only
      - "127.0.0.1:8765:8765"   # the live view (Foxglove WebSocket)
    # The 500 Hz plant thread runs on SCHED_FIFO (plant.rt_priority); a container needs
    # the capability, or the daemon warns and runs it on the normal scheduler.
    cap_add:
      - SYS_NICE
    ulimits:
      rtprio: 99
    healthcheck:
      test: ["CMD", "singulate", "client", "status", "--connect", "tcp/127.0.0.1:7447", "-q"]
      interval: 5s
      timeout: 10s
      retries: 12
      start_period: 5s
    restart: unless-stopped
    stop_signal: SIGTERM
    stop_grace_period: 5s

  client:
    build:
      context: ..
      dockerfile: docker/Dockerfile
      target: client
    image: singulate-client:latest
    command: ["python3", "examples/python/client.py", "--connect", "tcp/singulate:7447", "--count", "20"]
    depends_on:
      singulate:
        condition: service_healthy
    restart: "no"
