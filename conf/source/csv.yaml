# Time series exported by other trackers: ROOT/<case>/<angle>deg/<repeat>.csv
name: csv
root: ???
cutoff: 10.0
order: 3
options:
  time_column: t
  angle_column: theta
  angle_unit: rad
