"""A whole game as processes, one per node, as a user runs it (``scripts/run_game.sh``,
``python -m nash_cl_ros.launch``): ``run_game`` (the options and the run in three steps),
``plan`` (the settings checked, one command per node), ``watch`` (the launcher's monitor node
and the watch loop), ``progress`` (the progress line, for a terminal and for a pipe) and
``outcome`` (DIVERGED, FAILED or the table; the summary and the warnings). Every node process
is started and stopped by ``graph.supervisor``.

``host`` is a machine's nodes in one process (``--one-process``), the robot's and the bridge's too.

May import: ``core``, ``graph`` and ``robot`` (the node classes ``host`` hosts) (and names ``recording``'s recorder node, to see whether it is
installed). Never ``cli`` or ``bench``.
"""
