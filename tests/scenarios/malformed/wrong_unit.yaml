# expect: 5:14: tree.sequence[0].wait.duration: unknown key 'duration', did you mean 'duration_s'?
scenario: a unit left off the name
tree:
  sequence:
    - wait: {duration: 2}
