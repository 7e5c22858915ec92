# The default evaluation scenario: 2 minutes, three people, in the spirit of the paper's robot
# videos (section 3.2.3): "two to three individuals standing in front of the Nao robot, engaging
# in activities such as entering, standing, moving, waving, pointing, crossing arms, and leaving".
# Both conditions (screen-trained and VR-trained) are filmed on this same scenario.
#
# Angles: degrees from the robot's straight ahead, positive to the robot's left.
# Each event: start_s, action (enter, leave, move, stand, wave, point, cross_arms, converse),
# optional duration_s, talking, speed (slow/fast), at (point, converse), angle_deg/distance_m
# (enter, move), side (enter, leave). Between events a person stands, silent, facing the robot.
people:
  - name: person_a
    angle_deg: 40
    distance_m: 2.0
    present_at_start: true
    events:
      - {start_s: 0.5, action: stand, talking: true, duration_s: 3.5}
      - {start_s: 9, action: wave}
      - {start_s: 25, action: cross_arms, duration_s: 5}
      - {start_s: 33, action: converse, at: person_c, talking: true, duration_s: 2.5}
      - {start_s: 35.5, action: converse, at: person_c, duration_s: 2.5}
      - {start_s: 46, action: point, at: person_b, talking: true}
      - {start_s: 52, action: move, angle_deg: 55}
      - {start_s: 57, action: stand, talking: true, duration_s: 3}
      - {start_s: 64, action: leave, side: left}
      - {start_s: 80, action: enter, speed: fast, side: left, angle_deg: 45, distance_m: 1.5}
      - {start_s: 84, action: wave, talking: true}
      - {start_s: 95, action: point, at: person_c}
      - {start_s: 103, action: converse, at: person_b, talking: true, duration_s: 3}
      - {start_s: 106, action: converse, at: person_b, duration_s: 3}
      - {start_s: 110.5, action: cross_arms, duration_s: 5}
      - {start_s: 116.5, action: leave, side: left}
  - name: person_b
    angle_deg: -35
    distance_m: 1.7
    present_at_start: true
    events:
      - {start_s: 5, action: stand, talking: true, duration_s: 3}
      - {start_s: 14, action: point, at: person_c, talking: true}
      - {start_s: 22, action: wave, duration_s: 3}
      - {start_s: 29, action: move, distance_m: 1.2}
      - {start_s: 41, action: wave, talking: true}
      - {start_s: 50, action: cross_arms, talking: true}
      - {start_s: 58, action: move, angle_deg: -50, distance_m: 1.8}
      - {start_s: 70, action: point, at: person_c}
      - {start_s: 76, action: stand, talking: true, duration_s: 3}
      - {start_s: 88, action: leave, speed: fast, side: right}
      - {start_s: 97, action: enter, side: right, angle_deg: -30, distance_m: 2.0}
      - {start_s: 103, action: converse, at: person_a, duration_s: 3}
      - {start_s: 106, action: converse, at: person_a, talking: true, duration_s: 3}
      - {start_s: 112, action: wave}
  - name: person_c
    angle_deg: 0
    distance_m: 2.6
    events:
      - {start_s: 3, action: enter, side: right}
      - {start_s: 18, action: stand, talking: true}
      - {start_s: 33, action: converse, at: person_a, duration_s: 2.5}
      - {start_s: 35.5, action: converse, at: person_a, talking: true, duration_s: 2.5}
      - {start_s: 40, action: leave, speed: fast, side: left}
      - {start_s: 47, action: enter, speed: fast, side: right, angle_deg: -5, distance_m: 3.0}
      - {start_s: 55, action: wave, talking: true}
      - {start_s: 62, action: move, angle_deg: 15}
      - {start_s: 66, action: cross_arms}
      - {start_s: 77, action: point, at: person_b, talking: true}
      - {start_s: 85, action: stand, talking: true, duration_s: 3}
      - {start_s: 92, action: move, distance_m: 2.2}
      - {start_s: 98, action: wave, duration_s: 3}
      - {start_s: 108, action: point, at: person_a, talking: true}
      - {start_s: 114, action: leave, side: right}
