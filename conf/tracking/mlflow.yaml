# MLflow: a local SQLite store under runs/ by default; MLFLOW_TRACKING_URI or `uri` for a server.
# Every key (enabled, uri, experiment, log_tests, batch_size, system_metrics) takes its default
# from the schema, where each is stated once: tbexp/experiment/config/schema.py (TrackingConfig).
