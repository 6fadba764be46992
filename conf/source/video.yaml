# Real recordings: ROOT/<case>/<angle>deg/<repeat>.<mp4|mov|avi>, calibration in ROOT/tbexp.yaml
defaults:
  - /schema/source@_here_: video   # the schema: tbexp.sources.params.VideoParams (every key checked)
  - _self_

name: video
root: ???
fps: null                # override the file's frame rate (phones store playback rates)
confirm_fps: false
sanity: true             # check the swing frequency against the case model, and that the record settled
frequency_tolerance: 0.25  # relative mismatch that fails a test ("frame rate wrong?")
unsettled: warn          # warn | fail | ignore: a record that ends before the motion settled
cutoff: 10.0
order: 3
calibration: {}          # override keys of ROOT/tbexp.yaml (+source.calibration.scale_px_per_m=3900)
