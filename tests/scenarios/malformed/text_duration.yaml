# expect: 6:14: tree.sequence[1].wait.duration_s: expected a number >= 0 [s] or `$key`, got 'long'
scenario: a duration written as a word
tree:
  sequence:
    - say: Hello
    - wait: {duration_s: "long"}
