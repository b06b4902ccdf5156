# expect: 5:5: tree.retry.attempts: expected a whole number >= 1 or `$key`, got 'twice'
scenario: wrong type
tree:
  retry:
    attempts: twice
    child: {succeed: }
