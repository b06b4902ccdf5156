# The handover of a cup, with NICOL announcing each motion before it makes it (announce) or not (silent): the
# scenario of studies/announce_handover.yaml. A cup, a 7 cm mug and a box stand on the table; the operator decides
# whether NICOL moves the mug out of the way first (nobody answers: it does, after 10 s); then NICOL picks up the
# cup and offers it. Nobody takes it within $take_timeout_s: NICOL puts it back where it stood.
#   nicol-app run scenarios/announce_handover.yaml --set announce=false
#   nicol-app run scenarios/announce_handover.yaml --console      (answer the decision at the console)
scenario: announce_handover
description: >
  Greet the person, ask the operator whether to move the mug aside, find the cup, pick it up, offer it and wait
  for the person to take it; with announce on, NICOL says what it is about to do before each motion. If nobody
  takes the cup in time, NICOL puts it back and parks.
tick_rate_hz: 20
max_sim_time_s: 240
seed: 0
blackboard:
  announce: true            # false: NICOL moves without saying what it is about to do (the silent condition)
  take_timeout_s: 15        # how long NICOL holds the cup out before putting it back [s, robot clock]
  cup_position: [0.5, -0.3] # where the cup stands [m, table x y]; `locate` updates it
  mug_position: [0.5, 0.25] # where the mug stands [m, table x y]
  mug_aside: [0.42, 0.5]    # where the mug goes when it is moved out of the way [m, table x y]

world:
  objects:
    - {name: cup, shape: cylinder, position_xy_m: [0.5, -0.3], radius_m: 0.03, height_m: 0.14, mass_kg: 0.12,
       top_colour_rgb: [0.8, 0.1, 0.1], bottom_colour_rgb: [0.1, 0.2, 0.8]}
    - {name: mug, shape: cylinder, position_xy_m: [0.5, 0.25], radius_m: 0.04, height_m: 0.07, mass_kg: 0.1,
       top_colour_rgb: [0.1, 0.7, 0.2], bottom_colour_rgb: [0.1, 0.7, 0.2]}
    - {name: box, shape: box, position_xy_m: [0.7, 0.0], size_m: [0.06, 0.06, 0.1],
       top_colour_rgb: [0.9, 0.8, 0.1], bottom_colour_rgb: [0.9, 0.8, 0.1]}
  person:
    script:
      - {action: reach_handover, robot_says: please take it}   # when NICOL says "Please take it."
      - {action: grab, robot_hand_in_zone: true}                # once NICOL's hand is in the handover zone
      - {action: pull, after_s: 0.4, distance_m: 0.25}          # 0.4 s later, 25 cm back toward themselves

subtrees:
  move_the_mug_aside:
    sequence:
      - if:
          condition: {check: {value: $announce, op: "==", against: true}}
          then: {say: I will move the mug out of the way.}
      - pick_up: {arm: left, object: mug, at: $mug_position}
      - place: {arm: left, object: mug, at: $mug_position, to: $mug_aside}
      - park: left

  pick_up_the_cup:
    sequence:
      - name: find the cup
        if_capable:
          child: {locate: {object: cup, near: $cup_position, output: cup_position}}
          otherwise: {succeed: {}}   # no cameras: where it was put
      - look_at: $cup_position
      - if:
          condition: {check: {value: $announce, op: "==", against: true}}
          then: {say: I will pick up the cup.}
      - pick_up: {arm: right, object: cup, at: $cup_position}

  offer:
    sequence:
      - look_at: person_face
      - if:
          condition: {check: {value: $announce, op: "==", against: true}}
          then: {say: I will hold the cup out to you.}
      - move_to_handover_pose: {arm: right, output: handover_point}
      - say: Please take it.

  put_it_back:
    sequence:
      - show_expression: sadness
      - say: Never mind.
      - if:
          condition: {check: {value: $announce, op: "==", against: true}}
          then: {say: I will put the cup back.}
      - place: {arm: right, object: cup, at: $cup_position, to: $cup_position}
      - park: right
      - fail: nobody took the cup

tree:
  sequence:
    - look_at: person_face
    - show_expression: happiness
    - say: Hello! I have a cup for you.
    - name: move the mug?
      ask_operator:
        question: "Move the mug out of the way first?"
        options: ["yes", "no"]
        output: move_mug
        timeout_s: 10
        default: "yes"
    - if:
        condition: {check: {value: $move_mug, op: "==", against: "yes"}}
        then: {subtree: move_the_mug_aside}
    - subtree: pick_up_the_cup
    - subtree: offer
    - name: hand over
      selector:
        - sequence:
            - name: wait for the take
              timeout: {duration_s: $take_timeout_s, child: {wait_for_take: right}}
            - release: right
            - show_expression: happiness
            - say: Thank you!
            - if:
                condition: {check: {value: $announce, op: "==", against: true}}
                then: {say: I will put my arm down.}
            - park: right
        - subtree: put_it_back
