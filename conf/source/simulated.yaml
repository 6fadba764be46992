# Simulated tests: the exact event-driven solver (Cases 1, 2) or the general one (Case 3),
# with realistic repeat-to-repeat variation from the seed.
defaults:
  - /schema/source@_here_: simulated   # the schema: tbexp.sources.params.SimulatedParams (every key checked)
  - _self_

name: simulated
duration: 300.0          # s, the longest record
settle: 5.0              # s: a record ends this long after the pendulum comes to rest (as the videos)
rate: 240.0              # Hz, the camera's frame rate
solver: auto             # auto | exact | fast | dop853 (general = dop853)
noise:
  enabled: true
  release_angle_deg: 0.05   # rms scatter of the release angle
  restitution: 0.02         # rms scatter of r between repeats
  angle_deg: 0.005          # rms measurement noise on theta (camera tracking)
differentiate: auto      # theta' from the noisy angle (10 Hz Butterworth) when angle noise > 0
render: false            # true: route each repeat through render -> track (virtual experiment)
cutoff: 10.0
order: 3
options:                 # with render: true, keywords of render_video and track_video (+source.options.render.subframes=3)
  render: {}
  track: {}
