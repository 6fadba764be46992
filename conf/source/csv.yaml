# Time series exported by other trackers: ROOT/<case>/<angle>deg/<repeat>.csv
#
# Every key, its default and what it means is stated once, in tbexp.sources.params.CsvParams
# (the schema node below is generated from it, and every key is checked against it); this
# file states none of them. `tbexp source=csv --cfg job` prints them all. Keys:
#   root (required), sanity, frequency_tolerance, unsettled, cutoff, order, calibration.*
# Override on the command line, e.g. `tbexp source=csv source.root=DIR source.calibration.time_column=time`.
defaults:
  - /schema/source@_here_: csv   # the schema: tbexp.sources.params.CsvParams
  - _self_
