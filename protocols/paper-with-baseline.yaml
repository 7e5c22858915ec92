# The paper's study (protocols/paper.yaml, every number as the paper gives it) with one comparison the
# paper did not make: the robot's own head tracking as a baseline. The robot stage films a third
# video, the Nao driven by a stimulus-driven tracker modelled on NAOqi's ALBasicAwareness
# (study/robot/awareness.py, SemiEngaged), blinded like the two models' videos; each of the 36
# respondents rates all three, in an order from the Williams design for 3 conditions (6 orders,
# 2 experts and 4 novices each); the analysis takes Model as a three-level within factor with the
# Greenhouse-Geisser correction and Holm-adjusted pairs (analysis/paper-with-baseline.yaml).
# Everything else is protocols/paper.yaml's; `study validate protocols/paper-with-baseline.yaml`
# checks this file.
name: paper-with-baseline
description: >-
  Neural-network gaze control for a Nao robot: a screen experiment (2D animation, EyeLink 1000 Plus)
  and a VR experiment (3D animation, Oculus Quest 1), LSTM and Transformer gaze models, two robot
  videos and a questionnaire of 36 respondents; plus the robot's own awareness (an ALBasicAwareness-like
  tracker) as a third, blinded video and a three-level Model factor.
seed: 20240601

experiments:
  screen:
    schedule:
      fps: 24                       # 1920 x 1080 at 24 fps, about 10 min 40 s
      scenario_s: 5
      scenarios_by_people: {2: 32, 3: 64, 4: 32}
      person_angles_deg: [-60, -30, 30, 60]
      box_angle_deg: 0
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
  duration_s: 120                   # three comparable 2-minute videos
  conditions: [screen, vr, awareness]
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
  conditions: [screen, vr, awareness]   # videos A, B, C; orders from the Williams design for 3
  simulate:
    # Simulated respondents need a mean and SD for every statement, model and group. screen and vr
    # are the paper's Table 2; awareness has no published ratings: its cells are an ASSUMPTION for
    # trying the pipeline out (0.3 below the lower of the two models, their mean SD), to be
    # replaced by real respondents (survey.source: web or import).
    cells:
      s1:
        screen: {expert: {mean: 4.08, sd: 0.86}, novice: {mean: 3.54, sd: 0.87}}
        vr: {expert: {mean: 4.17, sd: 0.8}, novice: {mean: 3.67, sd: 0.62}}
        awareness: {expert: {mean: 3.78, sd: 0.83}, novice: {mean: 3.24, sd: 0.74}}
      s2:
        screen: {expert: {mean: 3.83, sd: 0.99}, novice: {mean: 3.46, sd: 0.91}}
        vr: {expert: {mean: 4.08, sd: 0.76}, novice: {mean: 3.67, sd: 0.69}}
        awareness: {expert: {mean: 3.53, sd: 0.88}, novice: {mean: 3.16, sd: 0.8}}
      s3:
        screen: {expert: {mean: 3.5, sd: 1.26}, novice: {mean: 2.79, sd: 0.91}}
        vr: {expert: {mean: 3.58, sd: 1.11}, novice: {mean: 2.96, sd: 0.98}}
        awareness: {expert: {mean: 3.2, sd: 1.19}, novice: {mean: 2.49, sd: 0.95}}
      s4:
        screen: {expert: {mean: 3.33, sd: 1.43}, novice: {mean: 2.46, sd: 0.76}}
        vr: {expert: {mean: 3.83, sd: 1.21}, novice: {mean: 2.88, sd: 0.78}}
        awareness: {expert: {mean: 3.03, sd: 1.32}, novice: {mean: 2.16, sd: 0.77}}
      s5:
        screen: {expert: {mean: 3.58, sd: 1.26}, novice: {mean: 2.75, sd: 0.92}}
        vr: {expert: {mean: 3.67, sd: 1.18}, novice: {mean: 3.08, sd: 0.91}}
        awareness: {expert: {mean: 3.28, sd: 1.22}, novice: {mean: 2.45, sd: 0.92}}
      s6:
        screen: {expert: {mean: 4.08, sd: 0.86}, novice: {mean: 3.88, sd: 0.73}}
        vr: {expert: {mean: 4.17, sd: 0.8}, novice: {mean: 3.83, sd: 0.62}}
        awareness: {expert: {mean: 3.78, sd: 0.83}, novice: {mean: 3.53, sd: 0.68}}
      s7:
        screen: {expert: {mean: 3.92, sd: 0.86}, novice: {mean: 3.46, sd: 0.91}}
        vr: {expert: {mean: 3.92, sd: 1.04}, novice: {mean: 3.5, sd: 0.71}}
        awareness: {expert: {mean: 3.62, sd: 0.95}, novice: {mean: 3.16, sd: 0.81}}
      s8:
        screen: {expert: {mean: 3.83, sd: 1.07}, novice: {mean: 3.33, sd: 0.85}}
        vr: {expert: {mean: 4.17, sd: 0.99}, novice: {mean: 3.46, sd: 0.91}}
        awareness: {expert: {mean: 3.53, sd: 1.03}, novice: {mean: 3.03, sd: 0.88}}
      s9:
        screen: {expert: {mean: 3.92, sd: 0.95}, novice: {mean: 3.67, sd: 0.69}}
        vr: {expert: {mean: 4.08, sd: 0.76}, novice: {mean: 3.67, sd: 0.62}}
        awareness: {expert: {mean: 3.62, sd: 0.85}, novice: {mean: 3.37, sd: 0.66}}
      s10:
        screen: {expert: {mean: 4.0, sd: 1.0}, novice: {mean: 3.25, sd: 0.88}}
        vr: {expert: {mean: 4.0, sd: 0.82}, novice: {mean: 3.42, sd: 0.7}}
        awareness: {expert: {mean: 3.7, sd: 0.91}, novice: {mean: 2.95, sd: 0.79}}

analysis:
  plan: ../analysis/paper-with-baseline.yaml
