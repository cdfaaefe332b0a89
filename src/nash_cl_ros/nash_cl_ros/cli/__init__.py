"""One module per ``python -m nash_cl_ros`` subcommand (``simulate``, ``info``, ``replay``,
``relearn``, ``report``, ``nash-gap``, ``bench``); each defines ``add_arguments(parser)`` and ``run(args)``.
The dispatch table is ``nash_cl_ros.__main__.COMMANDS``.

May import every layer below it: ``core``, ``graph``, ``robot``, ``recording``, ``bench``.
Nothing imports ``cli`` except the package's face (``__main__``).
"""
