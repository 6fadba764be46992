# Real recordings: ROOT/<case>/<angle>deg/<repeat>.<mp4|mov|avi>, calibration in ROOT/tbexp.yaml
name: video
root: ???
fps: null                # override the file's frame rate (phones store playback rates)
confirm_fps: false
cutoff: 10.0
order: 3
