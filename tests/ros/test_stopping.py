"""Where a requested stop may be raised (ros/stopping.py): never inside rclpy's Future and Task code,
whose half-built objects print a traceback when collected (seen once in a SIGTERM to a realtime launch:
"AttributeError: 'Task' object has no attribute '_exception'"); anywhere else at once."""
import signal
import sys

import pytest

from strainbeam_ros.ros import stopping


@pytest.fixture
def handler_state():
    saved = {s: signal.getsignal(s) for s in (*stopping.SIGNALS, signal.SIGALRM)}
    signal.signal(signal.SIGALRM, lambda *_: None)  # the retry timer must not end the test process
    stopping._requested.clear()
    yield
    signal.setitimer(signal.ITIMER_REAL, 0)
    stopping._requested.clear()
    for s, h in saved.items():
        signal.signal(s, h)


def _frame_in(filename):
    ns = {}
    exec(compile("import sys\ndef here():\n    return sys._getframe()\n", filename, "exec"), ns)
    return ns["here"]()


def test_a_signal_inside_rclpy_task_code_waits_for_the_next_instruction_outside(handler_state):
    import rclpy.task
    inside = _frame_in(rclpy.task.__file__)
    stopping._handle(signal.SIGTERM, inside)  # kept, not raised
    assert stopping._requested == [signal.SIGTERM]
    assert signal.getitimer(signal.ITIMER_REAL)[0] > 0  # retried shortly
    with pytest.raises(stopping.StopRequested) as e:
        stopping._handle(signal.SIGALRM, sys._getframe())  # the retry lands in ordinary code
    assert e.value.code == 0 and not stopping._requested


def test_a_signal_in_a_callback_that_a_task_runs_is_raised_at_once(handler_state):
    import rclpy.task
    callback = _frame_in(__file__)
    assert not stopping._in_rclpy_future(callback)
    assert stopping._in_rclpy_future(_frame_in(rclpy.task.__file__))
    with pytest.raises(stopping.StopRequested) as e:
        stopping._handle(signal.SIGINT, callback)
    assert e.value.code == 130
