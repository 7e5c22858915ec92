# The default evaluation scenario: 2 minutes, three people, in the spirit of the paper's robot
# videos (section 3.2.3): "two to three individuals standing in front of the Nao robot, engaging
# in activities such as entering, standing, moving, waving, pointing, crossing arms, and leaving".
# Every condition (the screen-trained and the VR-trained model, the awareness baseline) is
# filmed on this same scenario.
#
# People come and go often, and at times one person stands alone, so that every condition turns
# its head between people several times, however little its model was trained: the demo films
# the first 10 s, in which person_a is alone (0-2 s), then person_b (3.5-4.6 s), then person_c
# (6.1-7 s), then person_a again (from 8.7 s), with two people to choose between in between.
# Nobody stands nearer than 2 m on the robot's right, where the video camera stands.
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
      - {start_s: 0.3, action: stand, talking: true, duration_s: 2.0}
      - {start_s: 2.4, action: leave, speed: fast, side: left}
      - {start_s: 6, action: enter, side: left}
      - {start_s: 9.2, action: wave, talking: true}
      - {start_s: 15, action: converse, at: person_c, talking: true, duration_s: 3}
      - {start_s: 18, action: converse, at: person_c, duration_s: 3}
      - {start_s: 24, action: cross_arms, duration_s: 5}
      - {start_s: 31, action: point, at: person_b, talking: true}
      - {start_s: 37, action: move, angle_deg: 50}
      - {start_s: 42, action: stand, talking: true, duration_s: 3}
      - {start_s: 47, action: leave, side: left}
      - {start_s: 62, action: enter, speed: fast, side: left, angle_deg: 40, distance_m: 1.6}
      - {start_s: 65, action: wave, talking: true}
      - {start_s: 75, action: point, at: person_c}
      - {start_s: 84, action: converse, at: person_b, talking: true, duration_s: 3}
      - {start_s: 87, action: converse, at: person_b, duration_s: 3}
      - {start_s: 93, action: cross_arms, duration_s: 5}
      - {start_s: 101, action: leave, side: left}
      - {start_s: 110, action: enter, side: left}
      - {start_s: 114, action: wave, talking: true}
  - name: person_b
    angle_deg: -30
    distance_m: 2.2
    events:
      - {start_s: 1, action: enter, side: right}
      - {start_s: 5, action: leave, speed: fast, side: right}
      - {start_s: 11, action: enter, side: right, angle_deg: -30}
      - {start_s: 16, action: stand, talking: true, duration_s: 3}
      - {start_s: 22, action: wave, duration_s: 3}
      - {start_s: 27, action: move, angle_deg: -40, distance_m: 2.4}
      - {start_s: 36, action: point, at: person_a, talking: true}
      - {start_s: 44, action: cross_arms, talking: true}
      - {start_s: 52, action: stand, talking: true, duration_s: 3}
      - {start_s: 58, action: move, angle_deg: -25, distance_m: 2.0}
      - {start_s: 63, action: wave}
      - {start_s: 70, action: point, at: person_c}
      - {start_s: 75, action: leave, speed: fast, side: right}
      - {start_s: 80, action: enter, side: right, angle_deg: -30, distance_m: 2.2}
      - {start_s: 84, action: converse, at: person_a, duration_s: 3}
      - {start_s: 87, action: converse, at: person_a, talking: true, duration_s: 3}
      - {start_s: 93, action: stand, talking: true, duration_s: 3}
      - {start_s: 99, action: wave}
      - {start_s: 106, action: leave, side: right}
      - {start_s: 113, action: enter, speed: fast, side: right}
      - {start_s: 116, action: stand, talking: true, duration_s: 3}
  - name: person_c
    angle_deg: 0
    distance_m: 2.4
    events:
      - {start_s: 3.5, action: enter, side: left}
      - {start_s: 7.6, action: leave, speed: fast, side: right}
      - {start_s: 12, action: enter, side: left, angle_deg: 5}
      - {start_s: 15, action: converse, at: person_a, duration_s: 3}
      - {start_s: 18, action: converse, at: person_a, talking: true, duration_s: 3}
      - {start_s: 25, action: wave, talking: true}
      - {start_s: 31, action: move, angle_deg: 15}
      - {start_s: 37, action: cross_arms}
      - {start_s: 44, action: stand, talking: true, duration_s: 3}
      - {start_s: 50, action: leave, speed: fast, side: left}
      - {start_s: 55, action: enter, side: right, angle_deg: -5, distance_m: 2.6}
      - {start_s: 60, action: wave, talking: true}
      - {start_s: 66, action: point, at: person_b, talking: true}
      - {start_s: 76, action: move, distance_m: 2.2}
      - {start_s: 82, action: cross_arms}
      - {start_s: 90, action: leave, side: left}
      - {start_s: 97, action: enter, side: left, angle_deg: 10, distance_m: 2.5}
      - {start_s: 102, action: point, at: person_b, talking: true}
      - {start_s: 108, action: wave}
      - {start_s: 114, action: leave, side: left}
