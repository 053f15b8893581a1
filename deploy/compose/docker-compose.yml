# depth_server with Prometheus and Grafana:
#   docker compose -f deploy/compose/docker-compose.yml up --build
# gRPC on localhost:50051, Prometheus on :9090, Grafana on :3000 (dashboard
# "Depth service", anonymous viewer). Weights: put them in ./weights and set
# STEREO_WEIGHTS / VFM_WEIGHTS (paths under /models); without them the server
# runs the SGBM engine. A model repository instead: put one folder per model
# (each with a model.pbtxt) in ./model_repository and set
# MODEL_REPOSITORY=/model_repository (and DEFAULT_MODEL with several models);
# new weights renamed into it are loaded without a restart.
services:
  depth-server:
    build:
      context: ../..
    image: depth-server:latest
    environment:
      STEREO_WEIGHTS: ${STEREO_WEIGHTS:-}
      VFM_WEIGHTS: ${VFM_WEIGHTS:-}
      MODEL_REPOSITORY: ${MODEL_REPOSITORY:-}
      DEFAULT_MODEL: ${DEFAULT_MODEL:-}
    volumes:
      - ${WEIGHTS_DIR:-./weights}:/models:ro
      - ${MODEL_REPOSITORY_DIR:-./model_repository}:/model_repository:ro
    ports:
      - "50051:50051"
      - "9464:9464"
    stop_grace_period: 40s  # --drain_timeout_s is 30

  prometheus:
    image: prom/prometheus:v2.53.0
    command:
      - --config.file=/etc/prometheus/prometheus.yml
      - --storage.tsdb.retention.time=7d
    volumes:
      - ../prometheus:/etc/prometheus:ro
    ports:
      - "9090:9090"
    depends_on:
      - depth-server

  grafana:
    image: grafana/grafana:11.1.0
    environment:
      GF_AUTH_ANONYMOUS_ENABLED: "true"
      GF_AUTH_ANONYMOUS_ORG_ROLE: Viewer
    volumes:
      - ./grafana/provisioning:/etc/grafana/provisioning:ro
      - ./grafana/dashboards:/var/lib/grafana/dashboards:ro
    ports:
      - "3000:3000"
    depends_on:
      - prometheus
