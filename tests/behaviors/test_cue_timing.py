"""Cue timing is measured from what the robot reports, and every log record says which tick it belongs to."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

from nicol.app.runner import ScenarioRun
from nicol.app.study_log import read_log
from nicol.face.presets import PRESETS

CUES = """\
scenario: cues
tick_rate_hz: 20
world:
  person:
    script:
      - {action: reach_handover, at_s: 0.3}
tree:
  sequence:
    - look_at: person_face
    - show_expression: {expression: happiness, morph_steps: 3}
    - say: Hello there.
"""
PERIOD_S = 0.05


def _run(tmp_path: Path) -> tuple[ScenarioRun, list[dict[str, object]]]:
    path = tmp_path / "cues.yaml"
    path.write_text(CUES, encoding="utf-8")
    counter = itertools.count()
    seen: dict[str, bool] = {}
    run = ScenarioRun(
        path, log_path=tmp_path / "log.jsonl", output_dir=tmp_path / "out", wall_clock=lambda: next(counter) * 0.001
    )
    with run:

        def check(r: ScenarioRun) -> None:
            ids = [event.fields["cue_id"] for event in r.events.of_kind("cue")]
            ended = [ids.index(event.fields["cue_id"]) + 1 for event in r.events.of_kind("cue_ended")]
            if 1 in ended and "gaze" not in seen:  # the head is on the person's face when its cue ends
                solver = r.skills.social.solver
                face = r.skills.social.person_face().locate()
                assert face is not None
                yaw, pitch = (float(value) for value in r.robot.head.read())
                seen["gaze"] = solver.miss(yaw, pitch, face)[0] < 3.0
            if 2 in ended and "face" not in seen:
                seen["face"] = r.robot.face.current == PRESETS["happiness"]

        run.run(on_tick=check)
    assert seen == {"gaze": True, "face": True}
    return run, read_log(tmp_path / "log.jsonl")


def test_each_cue_is_asked_started_and_ended_on_both_clocks(tmp_path: Path) -> None:
    _, records = _run(tmp_path)
    ids = [r["cue_id"] for r in records if r["type"] == "cue"]
    assert len(set(ids)) == 3 and ids == sorted(ids)
    number = {cue_id: ids.index(cue_id) + 1 for cue_id in ids}  # 1, 2, 3 in the order asked
    asked = {number[r["cue_id"]]: r for r in records if r["type"] == "cue"}
    started = {number[r["cue_id"]]: r for r in records if r["type"] == "cue_started"}
    ended = {number[r["cue_id"]]: r for r in records if r["type"] == "cue_ended"}
    assert [asked[number]["cue"] for number in (1, 2, 3)] == ["gaze", "expression", "utterance"]
    assert set(started) == set(ended) == {1, 2, 3}
    for number in (1, 2, 3):
        for clock in ("sim_time_s", "wall_time_s"):
            assert asked[number][clock] <= started[number][clock] <= ended[number][clock]
        assert ended[number]["outcome"] == "reached"
    assert ended[1]["sim_time_s"] > asked[1]["sim_time_s"]  # the head took time to get there
    spoken_s = _utterance_s(tmp_path)
    speech_s = ended[3]["sim_time_s"] - asked[3]["sim_time_s"]
    assert abs(speech_s - spoken_s) <= PERIOD_S + 1e-6  # the audio's length, to one tick
    assert started[3]["sim_time_s"] - asked[3]["sim_time_s"] <= PERIOD_S + 1e-9
    walls = [r["wall_time_s"] for r in records if "wall_time_s" in r and r["type"] != "summary"]
    assert walls == sorted(walls) and all(math.isclose(w * 1000, round(w * 1000), abs_tol=1e-6) for w in walls)


def _utterance_s(tmp_path: Path) -> float:
    import wave

    wavs = sorted((tmp_path / "out").glob("*.wav"))
    if wavs:
        with wave.open(str(wavs[0])) as audio:
            return audio.getnframes() / audio.getframerate()
    from nicol.hardware.sim.speaker import estimated_speech_duration_s

    return estimated_speech_duration_s("Hello there.")


def test_every_record_carries_the_tick_it_belongs_to(tmp_path: Path) -> None:
    _, records = _run(tmp_path)
    timed = [r for r in records if r["type"] not in ("header", "world", "summary")]
    assert timed and all(isinstance(r["tick"], int) for r in timed)
    assert [r["tick"] for r in timed] == sorted(r["tick"] for r in timed)
    for record in timed:
        if record["type"] in ("status", "cue", "leaf_start", "leaf_end"):  # written during tree tick k: at k periods
            assert math.isclose(record["sim_time_s"], record["tick"] * PERIOD_S, abs_tol=1e-6), record
        if record["type"] in ("human", "world"):  # in the clock's advance before tick k
            assert (record["tick"] - 1) * PERIOD_S - 1e-6 <= record["sim_time_s"] <= record["tick"] * PERIOD_S + 1e-6
    assert {r["type"] for r in records} >= {"leaf_start", "leaf_end", "cue", "cue_started", "cue_ended", "human"}
