enabled: false
uri: null
experiment: tbexp-${study}   # one experiment per study (top-level key `study`)
log_tests: false
batch_size: 900
system_metrics: false       # MLflow system metrics (CPU, memory) on the case runs; needs psutil
