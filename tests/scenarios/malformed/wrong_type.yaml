# expect: 5:5: tree.retry.attempts: Input should be a valid integer
scenario: wrong type
tree:
  retry:
    attempts: twice
    child: {succeed: }
