# A small tree with a decision point, for the console's tests: greet, wait, ask, take the branch asked for.
scenario: console_check
tick_rate_hz: 20
max_sim_time_s: 120
blackboard:
  answer_within_s: 5   # the browser test gives the person at the page longer
  greeting: there
tree:
  sequence:
    - say: "Hello ${greeting}."
    - name: wait a moment
      wait: 1.0
    - name: ready?
      ask_operator: {question: "Is the person ready?", options: ["yes", "no"], output: ready, timeout_s: $answer_within_s, default: "no"}
    - name: branch
      selector:
        - name: go on
          sequence:
            - check: {value: $ready, op: "==", against: "yes"}
            - show_expression: happiness
            - note: went on
        - fail: the person was not ready
