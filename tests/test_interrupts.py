"""An interrupt swallowed on the way (as CasADi's overload dispatch can) is still raised."""

from __future__ import annotations

import os
import signal

import pytest

from balance_opt._util.interrupts import Remembered


def _swallowed_interrupt():
    try:
        os.kill(os.getpid(), signal.SIGINT)  # Python's handler raises KeyboardInterrupt here
    except BaseException:  # noqa: BLE001 - what a swallowing caller does
        pass


def test_a_swallowed_interrupt_is_raised_by_check_and_on_leaving():
    with pytest.raises(KeyboardInterrupt):
        with Remembered() as r:
            _swallowed_interrupt()
            assert r.interrupted
            r.check()
    with pytest.raises(KeyboardInterrupt):
        with Remembered():
            _swallowed_interrupt()  # never checked: leaving the block raises it


def test_the_handlers_are_restored_and_nothing_is_raised_without_an_interrupt():
    before = signal.getsignal(signal.SIGINT)
    with Remembered() as r:
        r.check()
    assert signal.getsignal(signal.SIGINT) is before and not r.interrupted


class _Swallowing:
    """A task whose run is interrupted inside a call that answers the interrupt with another error, as a
    CasADi call converting its arguments can ("Implicit conversion of symbolic CasADi type ...")."""

    def run(self):
        try:
            os.kill(os.getpid(), signal.SIGINT)
        except KeyboardInterrupt:
            raise TypeError("Implicit conversion of symbolic CasADi type to numeric matrix not supported.") from None
        return {}


class _Failing:
    def run(self):
        raise TypeError("a bad input")


def test_a_task_interrupted_inside_a_swallowing_call_ends_the_run_and_is_not_stored_as_failed():
    from balance_opt.batch.tasks import execute

    with pytest.raises(KeyboardInterrupt):
        execute(_Swallowing())
    out = execute(_Failing())  # without an interrupt the same error is the task's failure, with its reason
    assert out["status"] == "failed" and out["reason"] == "TypeError: a bad input"
