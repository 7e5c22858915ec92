# The questionnaire of Tabatabaei & Taheri (paper section 3.2.3, Table 1): after watching each robot
# video, respondents rate ten statements on a 5-point Likert scale. Anonymous: no names, no e-mail
# addresses; respondents are known only by a code.
id: nao_gaze_evaluation
title: How did the robot behave?
anonymous: true
consent: >-
  In this study you will watch two short videos of a Nao robot that turns its head towards the
  people in front of it, and say how much you agree with ten statements about each video. It takes
  about ten minutes. Participation is voluntary and anonymous: we do not ask for your name or
  e-mail address, and you can stop at any time. Your answers are used for research only.
instructions: >-
  Please watch the video, then indicate how much you agree with each statement about the robot in
  this video.
thanks: Thank you! Your answers have been saved. You can close this page now.

# The paper gives the verbal anchors of the two ends ('totally disagree' .. 'totally agree') and
# calls the midpoint neutral and 4 'agree' in its results (section 4.4).
scale:
  min: 1
  max: 5
  anchors:
    1: totally disagree
    2: disagree
    3: neutral
    4: agree
    5: totally agree

# Table 1, verbatim.
items:
  - id: s1
    text: I feel satisfied with the interaction of the robot in the video.
  - id: s2
    text: I'm satisfied with the robot's coordination with people's movements in the video.
  - id: s3
    text: I believe the robot in the video is a great social companion.
  - id: s4
    text: The robot's interaction with the people in the video felt remarkably human-like to me.
  - id: s5
    text: The robot in the video appears so lifelike that I can easily imagine it as a living being.
  - id: s6
    text: The robot in the video pays good attention to the people around it.
  - id: s7
    text: The robot behaved intelligently in the video.
  - id: s8
    text: In my opinion, the robot demonstrates a good understanding of the people in the video.
  - id: s9
    text: The robot in the video responded adeptly to the actions of the people.
  - id: s10
    text: The robot in the video exhibited a solid understanding of the actions of the people.

# The groups the paper discusses in section 4.4.
subscales:
  satisfaction: [s1, s2]
  human_likeness: [s3, s4, s5]
  attention_and_intelligence: [s6, s7]
  understanding: [s8, s9, s10]

# Age, gender and familiarity with robotics, as in the paper; familiarity gives the
# between-subjects factor Knowledge (experts: robotics experience; novices: none or little).
demographics:
  - id: age
    label: Your age (years)
    type: integer
    min: 16
    max: 99
  - id: gender
    label: Gender
    type: choice
    options:
      - {value: female, label: Female}
      - {value: male, label: Male}
      - {value: diverse, label: Diverse}
      - {value: undisclosed, label: Prefer not to say}
  - id: familiarity
    label: Your familiarity with robotics
    type: choice
    options:
      - {value: expert, label: "I have experience with robotics (study, work or research)"}
      - {value: novice, label: "None, or little knowledge of robots"}
group_by: familiarity
