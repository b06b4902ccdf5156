# expect: 5:5: world.person.hand_speed_m_s: Input should be greater than 0, got -0.4
scenario: negative speed
world:
  person:
    hand_speed_m_s: -0.4
tree: {succeed: }
