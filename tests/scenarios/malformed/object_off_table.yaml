# expect: 5:7: world.objects[0]: position_xy_m x = 1.4 m is off the table
scenario: object off the table
world:
  objects:
    - {name: cup, shape: cylinder, position_xy_m: [1.4, -0.3], radius_m: 0.03, height_m: 0.14}
tree: {succeed: }
