# expect: 5:5: tree.timeout.seconds: unknown key 'seconds'
scenario: unknown parameter
tree:
  timeout:
    seconds: 3
    duration_s: 3
    child: {succeed: }
