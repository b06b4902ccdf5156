# expect: 4:3: tree.timeout.duration_s: missing required key 'duration_s'
scenario: missing parameter
tree:
  timeout:
    child: {succeed: }
