# MLflow: a local SQLite store under runs/ by default; MLFLOW_TRACKING_URI or `uri` for a server.
enabled: true
uri: null
experiment: tbexp-${study}   # one experiment per study (top-level key `study`)
log_tests: true
batch_size: 900
system_metrics: false       # MLflow system metrics (CPU, memory) on the case runs; needs psutil
