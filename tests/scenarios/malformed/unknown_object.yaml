# expect: 4:12: tree.locate.object: no object 'cup' in the world (world.objects: grasp_object)
scenario: an object the world does not hold
tree:
  locate: {object: cup}
