# NICOL tidies the table: the person asks for three objects one by one; NICOL finds each by its description, picks
# it up with the arm that reaches it, puts two in their trays and hands the last one over.
#   nicol-app run scenarios/tidy_up.yaml
scenario: tidy up
description: >
  Three cylinders of different colours stand on both halves of the table. For each one the person asks for, NICOL
  says which it is looking for, finds it (the whole table is scanned), picks it up with the nearer arm and puts it
  in its tray, or, for the last one, hands it to the person. When two objects fit one description NICOL says it
  cannot tell which one is meant and goes on with the next.
tick_rate_hz: 20
max_sim_time_s: 240
seed: 0
blackboard:
  green_tray: [0.42, 0.52]    # table [x, y] [m]: where the green cylinder goes (left of NICOL)
  yellow_tray: [0.42, -0.52]  # and the yellow one (right)
  tidied: 0

world:
  objects:
    - {name: green_cylinder, shape: cylinder, position_xy_m: [0.55, 0.32], radius_m: 0.03, height_m: 0.14,
       top_colour_rgb: [0.1, 0.7, 0.2], bottom_colour_rgb: [0.1, 0.7, 0.2]}
    - {name: yellow_cylinder, shape: cylinder, position_xy_m: [0.55, -0.3], radius_m: 0.03, height_m: 0.14,
       top_colour_rgb: [0.9, 0.8, 0.1], bottom_colour_rgb: [0.9, 0.8, 0.1]}
    - {name: grasp_object, shape: cylinder, position_xy_m: [0.6, 0.05], radius_m: 0.03, height_m: 0.14,
       mass_kg: 0.12}
  person:
    script:
      - {action: reach_handover, robot_says: please take it}
      - {action: grab, robot_hand_in_zone: true}
      - {action: pull, after_s: 0.4, distance_m: 0.25}

subtrees:
  find_and_pick_up:  # the object named by $wanted, with the arm that reaches it (written to $arm)
    sequence:
      - say: "You asked for the ${wanted_words}."
      - locate: {object: $wanted, output: wanted_position}
      - look_at: $wanted_position
      - pick_up: {arm: auto, object: $wanted, at: $wanted_position}

  cannot_tell:
    sequence:
      - show_expression: sadness
      - say: "I cannot tell which ${wanted_words} you mean."
      - note: "could not take ${wanted}"
      - park: right
      - park: left

  put_in_tray:  # $wanted into $tray
    selector:
      - sequence:
          - subtree: find_and_pick_up
          - place: {arm: auto, object: $wanted, at: $wanted_position, to: $tray}
          - park: $arm
          - add: {key: tidied}
      - subtree: cannot_tell

  hand_over:  # $wanted to the person
    selector:
      - sequence:
          - subtree: find_and_pick_up
          - look_at: person_face
          - move_to_handover_pose: {arm: $arm, output: handover_point}
          - say: Please take it.
          - timeout: {duration_s: 15, child: {wait_for_take: $arm}}
          - release: $arm
          - show_expression: happiness
          - park: $arm
          - add: {key: tidied}
      - subtree: cannot_tell

tree:
  sequence:
    - look_at: person_face
    - show_expression: happiness
    - say: Hello! Tell me what to tidy up.
    - set: {key: wanted, value: green_cylinder}
    - set: {key: wanted_words, value: green cylinder}
    - set: {key: tray, value: $green_tray}
    - subtree: put_in_tray
    - set: {key: wanted, value: yellow_cylinder}
    - set: {key: wanted_words, value: yellow cylinder}
    - set: {key: tray, value: $yellow_tray}
    - subtree: put_in_tray
    - set: {key: wanted, value: grasp_object}
    - set: {key: wanted_words, value: red and blue cylinder}
    - subtree: hand_over
    - look_at: person_face
    - say: "That was ${tidied} of 3. Thank you!"
