# The person guides NICOL's grasping: they put the object somewhere in front of NICOL, NICOL finds it, picks it up
# and puts it back beside it, round after round.
#   nicol-app run scenarios/guided_grasp.yaml
scenario: guided grasp
description: >
  Each round NICOL asks the person to put the cup on the table in front of it, waits until it sees the cup, looks at
  it, picks it up and says so with a happy face, then puts it back on its left. When the cup is out of reach it
  looks sad and asks the person to move it closer. The number of rounds comes from the blackboard.
tick_rate_hz: 20
max_sim_time_s: 300
seed: 0
blackboard:
  rounds: 2
  put_back_at: [0.45, 0.12]   # where NICOL puts the cup after each round [m, table x y]

world:
  objects:
    - {name: grasp_object, shape: cylinder, position_xy_m: [0.45, 0.12], radius_m: 0.03, height_m: 0.14,
       mass_kg: 0.12}
  person:
    script:
      # Round 1: the cup goes down within reach.
      - {action: move_hand, robot_says: put the cup, to_m: [0.45, 0.12, 0.87]}
      - {action: grab}
      - {action: move_hand, to_m: [0.55, -0.30, 0.875]}
      - {action: release}
      - {action: withdraw}
      # Round 2: first too far away, then closer when asked.
      - {action: move_hand, robot_says: put the cup, to_m: [0.45, 0.12, 0.87]}
      - {action: grab}
      - {action: move_hand, to_m: [0.92, -0.80, 0.875]}
      - {action: release}
      - {action: withdraw}
      - {action: move_hand, robot_says: closer, to_m: [0.92, -0.80, 0.87]}
      - {action: grab}
      - {action: move_hand, to_m: [0.60, -0.40, 0.875]}
      - {action: release}
      - {action: withdraw}

subtrees:
  wait_until_seen:
    name: wait until I see the cup
    retry:
      attempts: 120
      child:
        sequence:
          - wait: 0.5
          - locate: {object: grasp_object, output: object_position}

  pick_it_up:
    sequence:
      - look_at: $object_position
      - pick_up: {arm: right, object: grasp_object, at: $object_position}
      - show_expression: happiness
      - say: Got it, thank you!
      - place: {arm: right, object: grasp_object, to: $put_back_at}

  missed:
    sequence:
      - show_expression: sadness
      - say: Oops, I missed it. Let me look again.
      - release: right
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
