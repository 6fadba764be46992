# Time series exported by other trackers: ROOT/<case>/<angle>deg/<repeat>.csv
defaults:
  - /schema/source@_here_: csv   # the schema: tbexp.sources.params.CsvParams (every key checked)
  - _self_

name: csv
root: ???
sanity: true             # check the swing frequency against the case model, and that the record settled
frequency_tolerance: 0.25  # relative mismatch that fails a test ("frame rate wrong?")
unsettled: warn          # warn | fail | ignore: a record that ends before the motion settled
cutoff: 10.0
order: 3
calibration: {}          # override keys of ROOT/tbexp.yaml (+source.calibration.time_column=time)
