# NICOL hands the grasp object to the person across the table.
#   nicol-app run scenarios/handover.yaml             (simulator)
#   nicol-app run scenarios/handover.yaml --show      (with the live tree)
scenario: handover
description: >
  Greet the person, find the object on the table, pick it up, offer it in front of them, wait until they take
  it, let go and thank them. If they withdraw their hand, keep holding and wait; if the object slips, look sad,
  say so and try the pick-up once more.
tick_rate_hz: 20
max_sim_time_s: 180
seed: 0
skills:
  vision_pipeline: colour   # the colour detector + MLP: the most accurate shipped locator
blackboard:
  gaze_at_person: true      # false: NICOL never turns its head to the person (the gaze-off condition of a study)

world:
  objects:
    - {name: grasp_object, shape: cylinder, position_xy_m: [0.55, -0.35], radius_m: 0.03, height_m: 0.14,
       mass_kg: 0.12}
  person:
    script:
      - {action: reach_handover, robot_says: please take it}
      - {action: grab, robot_hand_in_zone: true}
      - {action: pull, after_s: 0.4, distance_m: 0.25}

subtrees:
  look_at_the_person:
    if:
      condition: {check: {value: $gaze_at_person, op: "==", against: true}}
      then: {look_at: person_face}

  greet:
    sequence:
      - subtree: look_at_the_person
      - show_expression: {expression: neutral, morph_steps: 1}
      - show_expression: {expression: happiness, morph_steps: 6}
      - say: Hello! I will hand you the cup.

  pick_up_once:
    sequence:
      - name: find the object
        if_capable:
          child: {locate: {object: grasp_object, output: object_position}}
          otherwise: {set: {key: object_position, value: [0.55, -0.35]}}   # no cameras: where it was put
      - look_at: $object_position
      - pick_up: {arm: right, object: grasp_object, at: $object_position}
      - set: {key: picked_up, value: true}

  say_what_went_wrong:
    sequence:
      - show_expression: sadness
      - selector:
          - sequence:
              - check: {value: $picked_up, op: "==", against: true}
              - say: Oh no, it slipped. Let me try again.
          - say: I could not pick it up. Let me try again.
      - release: right
      - park: right
      - fail: the pick-up did not work

  offer:
    sequence:
      - subtree: look_at_the_person
      - move_to_handover_pose: {arm: right, output: handover_point}
      - show_expression: {expression: neutral, morph_steps: 3}
      - say: Please take it.

  wait_for_the_person:
    selector:
      - name: they take it
        parallel:
          policy: one
          children:
            - wait_for_take: right
            - name: hand withdrawn
              sequence:
                - timeout: {duration_s: 8, child: {until: {child: {person_hand_near: {point_m: $handover_point, radius_m: 0.2}}}}}
                - until: {child: {inverter: {child: {person_hand_near: {point_m: $handover_point, radius_m: 0.3}}}}}
                - fail: the person withdrew their hand
      - name: keep holding
        sequence:
          - say: I will keep holding it for you.
          - timeout: {duration_s: 15, child: {wait_for_take: right}}

tree:
  sequence:
    - subtree: greet
    - name: pick up, retry once if it slips
      retry:
        attempts: 2
        child:
          selector:
            - sequence:
                - set: {key: picked_up, value: false}
                - subtree: pick_up_once
                - guard:
                    condition: {holding: {arm: right, object: grasp_object}}
                    child: {subtree: offer}
            - subtree: say_what_went_wrong
    - name: hand over
      selector:
        - sequence:
            - subtree: wait_for_the_person
            - release: right
            - show_expression: happiness
            - say: Thank you!
            - park: right
        - sequence:
            - show_expression: sadness
            - say: Never mind, I will put it back.
            - place: {arm: right, object: grasp_object, to: $object_position}
            - park: right
            - fail: the person did not take the object
