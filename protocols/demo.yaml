# The paper's study scaled down so that `study run protocols/demo.yaml` finishes in a few minutes
# on a 2-core machine: fewer scenarios, participants, folds and epochs, and 10-second videos.
name: demo
description: The paper's study in miniature, for trying the tool out.
seed: 7

experiments:
  screen:
    schedule:
      scenarios_by_people: {2: 4, 3: 8, 4: 4}   # 16 scenarios, 80 s
    stimuli:
      width_px: 480                             # the paper's clip is 1920 x 1080; AOIs stay in display px
      height_px: 270
    participants:
      count: 4
      simulation:
        attention:
          model: social                         # issue 29's social gaze (salience: earlier runs)
    window_sizes: [12, 24]
  vr:
    schedule:
      permutations: 4                           # 4 x 6 = 24 situations, 120 s
    stimuli:
      width_px: 960                             # the paper's clip: 2880 x 1440
    participants:
      count: 4
      simulation:
        attention:
          model: social
    window_sizes: [30]

models:
  folds: 3
  max_epochs: 4
  patience: 2
  n_jobs: 2

robot:
  duration_s: 10
  perception:
    # The predictors read what the perception chain computes from simulated sensors, not the
    # scenario's true features; the report's robot section shows perceived against true. It adds
    # about 2 s to the robot stage.
    source: simulated
    # The paper's Kinect 2 ("the position, sound direction, and actions of individuals in front of
    # the robot", section 3.2.3), 1.2 m behind the robot and 1 m up so that its 70-deg view covers
    # the layouts' people at +-60 deg, and a ReSpeaker 4-mic array on the robot's head (the
    # benchmark's set-up, benchmarks/perception.py; protocols/paper.yaml hears with the Kinect's
    # own array). `study robot live --perception` and `study robot perceive` read the same keys.
    sensors:
      sensor: kinect_v2
      pose: {position_m: [-1.2, 0.0, 1.0]}
      sound:
        array: respeaker_4mic
        pose: {position_m: [0.0, 0.0, 0.5]}

survey:
  respondents: {experts: 4, novices: 8}
