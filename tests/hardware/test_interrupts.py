"""A step that Ctrl-C cannot split: the SIGINT waits for the step, then reaches the handler that was in place."""

from __future__ import annotations

import os
import signal
import threading

import pytest

from nicol.hardware.interrupts import interrupts_deferred
from nicol.hardware.native_output import quiet_native_output


def test_a_ctrl_c_inside_the_step_is_raised_once_the_step_is_done() -> None:
    done: list[str] = []
    with pytest.raises(KeyboardInterrupt), interrupts_deferred():
        signal.raise_signal(signal.SIGINT)
        signal.raise_signal(signal.SIGINT)  # pressed twice: still one stop
        done.append("the rest of the step")
    assert done == ["the rest of the step"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_step_without_ctrl_c_leaves_the_handler_as_it_was() -> None:
    with interrupts_deferred(), interrupts_deferred():
        pass
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_outside_the_main_thread_the_step_runs_as_it_is() -> None:
    seen: list[object] = []

    def step() -> None:
        with interrupts_deferred():
            seen.append(signal.getsignal(signal.SIGINT))

    worker = threading.Thread(target=step)
    worker.start()
    worker.join()
    assert seen == [signal.default_int_handler]


def test_a_ctrl_c_while_native_output_is_silenced_comes_after_the_descriptors_are_back(
    capfd: pytest.CaptureFixture[str],
) -> None:
    with pytest.raises(KeyboardInterrupt), quiet_native_output((1,)):
        signal.raise_signal(signal.SIGINT)
        os.write(1, b"silenced\n")  # as native code prints
    os.write(1, b"shown\n")
    assert capfd.readouterr().out == "shown\n"
