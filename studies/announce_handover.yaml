# Does announcing the intention before moving make the handover smoother? The cup handover with NICOL saying what
# it is about to do before each motion (announce) or moving without a word (silent), counterbalanced (a Williams
# design over two conditions: P01 and P03 start with announce, P02 and P04 with silent).
#   nicol-app study check studies/announce_handover.yaml
#   nicol-app study run studies/announce_handover.yaml --participant P01 --field experimenter=AB
#   nicol-app study status studies/announce_handover.yaml
#   nicol-app study report studies/announce_handover.yaml --report-dir report
study: announce_handover
description: >
  Does announcing the intention before moving make the handover smoother? The same cup handover, with NICOL
  announcing each motion before it starts (announce) or not (silent); the person's take latency is the measure.
conditions:
  - name: announce
    scenario: ../scenarios/announce_handover.yaml
    blackboard: {announce: true}
  - name: silent
    scenario: ../scenarios/announce_handover.yaml
    blackboard: {announce: false}
design: latin_square
trials_per_participant: 2
participants: [P01, P02, P03, P04]
log_fields:
  site: Hamburg
  experimenter: null       # give it at the session: --field experimenter=AB
measures:
  - name: take_latency_s
    from: {cue: utterance, text: "Please take it.", at: start}
    to: {person: person_took}
    description: from NICOL starting to say "Please take it." to the person holding the cup alone
