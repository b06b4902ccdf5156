# The handover with a decision point for the operator (Wizard-of-Oz): after the greeting NICOL asks whether the
# person wants the cup; the operator answers at the console (docs/console.md), or nobody does and the default,
# yes, is taken after 20 s of robot time.
#   nicol-app run scenarios/handover_ask.yaml --console     (open the address it prints)
scenario: handover_ask
description: >
  Greet the person and ask whether they want the cup; the operator says what the person answered. Yes: find the
  object, pick it up, offer it, wait until they take it, let go and thank them (as the handover does). No: say
  so kindly and end without moving the arm.
tick_rate_hz: 20
max_sim_time_s: 180
seed: 0
skills:
  vision_pipeline: colour   # the colour detector + MLP: the most accurate shipped locator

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
  greet:
    sequence:
      - look_at: person_face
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
      - look_at: person_face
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

  hand_it_over:
    sequence:
      - say: Here it comes.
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

tree:
  sequence:
    - subtree: greet
    - say: Would you like the cup?
    - name: does the person want it?
      ask_operator:
        question: "Did the person say they want the cup?"
        options: ["yes", "no"]
        output: wants_cup
        timeout_s: 20
        default: "yes"
    - name: as the person wants
      selector:
        - name: they want it
          sequence:
            - check: {value: $wants_cup, op: "==", against: "yes"}
            - subtree: hand_it_over
        - name: they do not
          sequence:
            - show_expression: neutral
            - say: Alright, I will leave it on the table.
