# expect: 6:7: tree.sequence[1].show_expression.expression: unknown expression; did you mean 'happiness'?
scenario: an expression the face does not have
tree:
  sequence:
    - say: Hello
    - show_expression: hapiness
