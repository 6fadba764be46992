enabled: false
uri: null
experiment: tbexp
log_tests: false
batch_size: 900
