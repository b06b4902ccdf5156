# expect: 3:11: include[0]: the file includes itself (includes_itself.yaml -> includes_itself.yaml)
scenario: includes itself
include: [includes_itself.yaml]
tree: {succeed: }
