# Real recordings: ROOT/<case>/<angle>deg/<repeat>.<mp4|mov|avi>, calibration in ROOT/tbexp.yaml
#
# Every key, its default and what it means is stated once, in tbexp.sources.params.VideoParams
# (the schema node below is generated from it, and every key is checked against it); this
# file states none of them. `tbexp source=video --cfg job` prints them all. Keys:
#   root (required), fps, confirm_fps, sanity, frequency_tolerance, unsettled, cutoff, order, calibration.*
# Override on the command line, e.g. `tbexp source=video source.root=DIR source.calibration.scale_px_per_m=3900`.
defaults:
  - /schema/source@_here_: video   # the schema: tbexp.sources.params.VideoParams
  - _self_
