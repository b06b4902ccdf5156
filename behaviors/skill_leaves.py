"""Leaves that call NICOL's skills: gaze, face, speech, vision, reach and grasp."""

from __future__ import annotations

from nicol.behaviors.registry import NodeRegistry


def register(registry: NodeRegistry) -> None:
    pass
