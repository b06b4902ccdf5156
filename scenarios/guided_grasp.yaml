# The person guides NICOL's grasping: they put the object somewhere in front of NICOL, NICOL finds it, picks it up
# and puts it back beside it, round after round.
#   nicol-app run scenarios/guided_grasp.yaml
scenario: guided grasp
description: >
  Each round NICOL asks the person to put the cup on the table in front of it, waits until it sees the cup standing
  somewhere new, looks at it, picks it up and says so with a happy face, then puts it back down where it was. When
  the cup is out of reach it looks sad and asks the person to move it closer. The number of rounds comes from the
  blackboard.
tick_rate_hz: 20
max_sim_time_s: 300
seed: 0
skills:
  vision_pipeline: colour   # the colour detector + MLP: the most accurate shipped locator
blackboard:
  rounds: 2
  last_position: [0.45, 0.12]   # where the cup stood last [m, table x y]: it starts out of NICOL's view, on its left

world:
  objects:
    - {name: grasp_object, shape: cylinder, position_xy_m: [0.45, 0.12], radius_m: 0.03, height_m: 0.14,
       mass_kg: 0.12}
  person:
    script:
      # Round 1: the cup goes down within reach (lifted over the table, set down, hand back).
      - {action: move_hand, robot_says: put the cup, to_m: [0.45, 0.12, 0.87]}
      - {action: grab}
      - {action: move_hand, to_m: [0.45, 0.12, 0.95]}
      - {action: move_hand, to_m: [0.55, -0.30, 0.95]}
      - {action: move_hand, to_m: [0.55, -0.30, 0.875]}
      - {action: release}
      - {action: withdraw}
      # Round 2: from where NICOL put it down, first too far away, then closer when asked.
      - {action: move_hand, robot_says: put the cup, to_m: [0.55, -0.30, 0.87]}
      - {action: grab}
      - {action: move_hand, to_m: [0.55, -0.30, 0.95]}
      - {action: move_hand, to_m: [0.92, -0.80, 0.95]}
      - {action: move_hand, to_m: [0.92, -0.80, 0.875]}
      - {action: release}
      - {action: withdraw}
      - {action: move_hand, robot_says: closer, to_m: [0.92, -0.80, 0.87]}
      - {action: grab}
      - {action: move_hand, to_m: [0.92, -0.80, 0.95]}
      - {action: move_hand, to_m: [0.52, -0.36, 0.95]}
      - {action: move_hand, to_m: [0.52, -0.36, 0.875]}
      - {action: release}
      - {action: withdraw}

subtrees:
  wait_until_seen:
    name: wait until I see the cup standing still somewhere new
    retry:
      attempts: 120
      child:
        sequence:
          - wait: 0.5
          - locate: {object: grasp_object, output: first_look}
          - wait: 0.5
          - locate: {object: grasp_object, output: object_position}
          - near: {a: $first_look, b: $object_position, within_m: 0.01}
          - inverter: {child: {near: {a: $object_position, b: $last_position, within_m: 0.05}}}

  pick_it_up:
    sequence:
      - look_at: $object_position
      - pick_up: {arm: right, object: grasp_object, at: $object_position}
      - show_expression: happiness
      - say: Got it, thank you!
      - place: {arm: right, object: grasp_object, to: $object_position}
      - set: {key: last_position, value: $object_position}
      - park: right

  missed:
    sequence:
      - show_expression: sadness
      - say: Oops, I missed it. Let me look again.
      - release: right
      - park: right
      - fail: missed the cup

  too_far:
    sequence:
      - show_expression: sadness
      - say: I cannot reach it there. Could you move it closer to me?
      - wait: 5   # give them time to move it before looking again
      - fail: out of reach

tree:
  sequence:
    - look_at: person_face
    - show_expression: neutral
    - say: Let us practise grasping together.
    - repeat:
        times: $rounds
        child:
          sequence:
            - look_at: person_face
            - show_expression: neutral
            - say: Please put the cup on the table in front of me.
            - name: try until I have it
              retry:
                attempts: 4
                child:
                  sequence:
                    - subtree: wait_until_seen
                    - if:
                        condition: {can_reach: {arm: right, object: grasp_object, at: $object_position}}
                        then:
                          selector:
                            - subtree: pick_it_up
                            - subtree: missed
                        else: {subtree: too_far}
    - show_expression: happiness
    - say: That was fun. Thank you!
