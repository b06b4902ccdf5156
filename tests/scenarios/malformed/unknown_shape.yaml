# expect: 5:20: world.objects[0].shape: Input should be 'cylinder' or 'box'
scenario: unknown shape
world:
  objects:
    - {name: ball, shape: sphere, position_xy_m: [0.5, -0.3], radius_m: 0.03}
tree: {succeed: }
