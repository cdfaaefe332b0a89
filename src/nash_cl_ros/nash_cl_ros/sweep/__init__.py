"""Sweeps: many learning runs over gains, seeds and initial states, as batches on the machine's
cores or a Dask distributed cluster, with one row per run (``results.csv``), a summary and plots.

``spec`` turns what varies into validated run configs; ``rows`` makes each run's row from its
``core.runs.batched.RunOutcome``; ``engines`` runs batches (local processes, Dask); ``runner``
streams the rows to the CSV; ``plots`` draws them.

    from nash_cl_ros import sweep
    result = sweep.run("config/two_player.yaml", set={"learner.eta_a1": [1, 5, 10]}, out="sweep_out")

May import: ``core`` (and dask, matplotlib). Never ``graph``, ``robot``, ``recording``, ``bench``,
``cli`` or the launcher.
"""
from .runner import SweepResult, run  # noqa: F401
