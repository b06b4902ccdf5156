# expect: 6:1: YAML syntax:
scenario: syntax error
tree:
  sequence: [wait: 1,
    note: "unclosed
