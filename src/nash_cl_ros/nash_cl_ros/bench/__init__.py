"""Benchmarks that print numbers (never tests): ``core`` (the learner's step), ``graph`` (the node
graph's round trip, lockstep cycle, realtime capacity and QoS), ``recorder`` (recording throughput),
``messages`` (the per-message cost of the hot topics, typed against raw), ``sweep`` (the
batched sweep's run-steps per second against serial simulate), and ``synthetic_run``, a lockstep game published in-process that the recorder benchmark and
the recording tests use; ``echo`` and ``messages_echo`` are the echo processes of ``graph`` and
``messages`` (``python -m nash_cl_ros.bench.echo``).

May import: ``core``, ``graph``, ``recording``, ``sweep``. Never ``cli`` or the launcher (it starts the
launcher as a process when it needs one).
"""
