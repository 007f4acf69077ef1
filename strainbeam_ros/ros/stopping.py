"""A requested stop (SIGINT, SIGTERM) that ends a node without a traceback.

rclpy's own handlers shut the context down from inside the signal handler, while the main thread
may be in the middle of a publish or a callback: that publish then raises `RCLError: publisher's
context is invalid`, a spin `ExternalShutdownException`.  Here the context stays valid until the
node's `main()` has left its loop: the handler raises `StopRequested` (a BaseException, so that no
`except Exception` of a callback swallows it) at the next Python instruction of the main thread,
`main()` catches it, destroys the node and shuts the context down itself.  Further signals are
ignored while the node finalizes (the launcher escalates to SIGKILL after its grace period).

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stopping.install()
    try:
        ...
    except stopping.StopRequested as e:
        return e.code

Exit codes of a stopped node: 130 after SIGINT (interrupted, as the CLI), 0 after SIGTERM (a
service manager's ordinary stop).
"""
from __future__ import annotations

import signal

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopRequested(BaseException):
    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    @property
    def code(self) -> int:
        return 130 if self.signum == signal.SIGINT else 0


def _raise(signum, frame):
    for s in SIGNALS:
        signal.signal(s, signal.SIG_IGN)
    raise StopRequested(signum)


def install() -> None:
    """SIGINT and SIGTERM raise StopRequested once (call after rclpy.init with SignalHandlerOptions.NO)."""
    for s in SIGNALS:
        signal.signal(s, _raise)


def ignore() -> None:
    """From here on (finalizing) a signal changes nothing."""
    for s in SIGNALS:
        signal.signal(s, signal.SIG_IGN)


def spin(node, period: float = 0.1) -> None:
    """rclpy.spin with a bounded wait: without rclpy's handlers nothing wakes an unbounded wait, so the
    handler's StopRequested is raised within `period` of the signal."""
    import rclpy.executors

    executor = rclpy.executors.SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        while node.context.ok():
            executor.spin_once(timeout_sec=period)
    finally:
        executor.remove_node(node)
