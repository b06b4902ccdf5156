# The handover with and without NICOL looking at the person, counterbalanced (a Williams design over two
# conditions: half the participants start with gaze on, half with gaze off).
#   nicol-app study run studies/gaze_handover.yaml --participant P01
#   nicol-app study status studies/gaze_handover.yaml
#   nicol-app study report studies/gaze_handover.yaml --report-dir report
study: gaze_handover
description: >
  Does NICOL's gaze at the person change how fast they take the cup? The same handover scenario, with NICOL
  looking at the person's face while greeting and offering (gaze-on) or never turning its head to them (gaze-off).
conditions:
  - name: gaze-on
    scenario: ../scenarios/handover.yaml
    blackboard: {gaze_at_person: true}
  - name: gaze-off
    scenario: ../scenarios/handover.yaml
    blackboard: {gaze_at_person: false}
design: latin_square
trials_per_participant: 2
log_fields:
  site: Hamburg
  experimenter: null       # give it at the session: --field experimenter=AB
measures:                  # the study's own, beside the report's built-in figures (docs/studies.md)
  - name: take_latency_s
    from: {cue: utterance, text: "Please take it.", at: start}
    to: {person: person_took}
    description: from NICOL starting to ask the person to take the cup to the person holding it alone
