# expect: 7:9: subtrees.again.sequence[1].subtree: subtree 'again' uses itself (again -> again)
scenario: a subtree that uses itself
subtrees:
  again:
    sequence:
      - wait: 1
      - subtree: again
tree: {subtree: again}
