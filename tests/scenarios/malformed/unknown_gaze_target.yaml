# expect: 4:3: tree.look_at.target: unknown gaze target; did you mean 'person_face'?
scenario: a gaze target misspelt
tree:
  look_at: persons_face
