# expect: 5:7: tree.sequence[0].check: blackboard key 'object_position' is read here before any node writes it
scenario: read before write
tree:
  sequence:
    - check: {value: $object_position, op: "!=", against: null}
    - set: {key: object_position, value: [0.5, -0.3]}
