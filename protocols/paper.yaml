# The whole study of Tabatabaei & Taheri (paper sections 3 and 4), every number as the paper gives it.
# Keys left out take the paper's defaults; `study validate protocols/paper.yaml` checks this file.
name: paper
description: >-
  Neural-network gaze control for a Nao robot: a screen experiment (2D animation, EyeLink 1000 Plus)
  and a VR experiment (3D animation, Oculus Quest 1), LSTM and Transformer gaze models, two robot
  videos and a questionnaire of 36 respondents.
seed: 20240601

experiments:
  screen:
    schedule:
      fps: 24                       # 1920 x 1080 at 24 fps, about 10 min 40 s
      scenario_s: 5
      scenarios_by_people: {2: 32, 3: 64, 4: 32}
      person_angles_deg: [-60, -30, 30, 60]
      box_angle_deg: 0
    stimuli:                        # the clip the eye tracker's display shows (runs/paper/stimuli/screen/)
      render: true                  # false: the areas of interest only, no video
      voices: true                  # espeak-ng's voices; the paper gives the 2D clip no lines (study.stimuli.voices)
    participants:
      source: simulate
      count: 15                     # 9 men and 6 women, age 25.4 +- 3.14
      simulation:
        attention:
          model: social             # issue 29's social gaze; salience reproduces earlier runs
    window_sizes: [12, 24, 48]      # 0.5, 1 and 2 s
  vr:
    schedule:
      step_s: 0.04
      situation_s: 5
      situations_per_permutation: 6 # 20 standing permutations x 6 = 120 situations, 10 minutes
      person_angles_deg: [-45, 0, 45]
    stimuli:                        # the headset's clip: 360-degree equirectangular, 25 fps
      width_px: 2880                # 2880 x 1440
      voices: true                  # the paper's lines of section 3.1.2
    participants:
      source: simulate
      count: 15                     # age 24.0 +- 0.65
      simulation:
        attention:
          model: social
    # The paper calls this window "1 second (30 frames)" although its VR time step is 0.04 s;
    # 30 steps (1.2 s) are kept because the paper's parameter counts depend on them.
    window_sizes: [30]

models:
  architectures: [lstm, transformer]
  folds: 10
  batch_size: 20
  learning_rate: 0.001
  patience: 10
  # The paper stopped on test accuracy, which leaks the test fold into model selection;
  # `test` reproduces it, `validation` (the default) stops on held-out training situations.
  early_stopping: validation

robot:
  duration_s: 120                   # two comparable 2-minute videos
  perception:
    # The paper's sensor: "we incorporated the Kinect 2 sensor" for "the position, sound direction, and
    # actions of individuals in front of the robot", its actions found "by leveraging specific thresholds
    # and utilizing kinematics energy" and the sound's direction from "Kinect 2's high-quality microphone
    # arrays" (section 3.2.3; section 4.4 and Figure 8 show the Kinect beside the Nao). The paper does not
    # say where the Kinect stood: 1.2 m behind the robot and 1 m up, its 70-deg view covers the layouts'
    # people at +-60 deg (one on the robot's head would see +-35 deg only; docs/perception.md). The
    # thresholds are study's defaults, each with its reason (study/perception/config.py): the paper gives
    # none. `study robot live --perception` and `study robot perceive` read these keys.
    sensors:
      sensor: kinect_v2             # 25 joints, 0.5-4.5 m, 70 x 60 deg
      pose: {position_m: [-1.2, 0.0, 1.0]}
      sound:
        array: kinect_v2            # the Kinect's own 4 microphones, on its bar
        pose: {position_m: [-1.2, 0.0, 1.0]}

survey:
  questionnaire: ../questionnaires/nao_gaze_evaluation.yaml
  respondents: {experts: 12, novices: 24}

analysis:
  plan: ../analysis/paper.yaml
