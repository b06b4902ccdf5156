# expect: 5:7: tree.sequence[0]: a node is a mapping with one key, its type (and optionally `name:`); got keys wait, note
scenario: a child indented too far
tree:
  sequence:
    - wait: 1
      note: hello
