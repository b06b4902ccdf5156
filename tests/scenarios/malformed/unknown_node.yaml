# expect: 6:7: tree.sequence[1].wiat: unknown node 'wiat'; did you mean 'wait'?
scenario: unknown node
tree:
  sequence:
    - wait: 1
    - wiat: 2
