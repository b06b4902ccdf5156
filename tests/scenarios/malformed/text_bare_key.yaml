# expect: 6:7: tree.sequence[0].say.text: write ${round} to put the value of 'round' here (or $$round for the text $round)
scenario: a blackboard key in a sentence without braces
blackboard: {round: 1}
tree:
  sequence:
    - say: "Round $round."
