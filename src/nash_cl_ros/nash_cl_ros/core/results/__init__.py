"""What a run reports: ``summary`` (the per-player table, JSON, warnings) and ``progress`` (the
one progress line updated in place).

May import: ``core.errors``, ``core.games``, ``core.analysis``.
"""
