"""Pure numerical layer of nash_cl: numpy/scipy only, no ROS imports.

Equation names in comments refer to Kamalapurkar, Klotz & Dixon,
"Concurrent learning-based online approximate feedback-Nash equilibrium
solution of N-player nonzero-sum differential games" (shared/paper).

Sub-packages by concept, lowest first; each imports only ``errors``, its own sub-package and
lower ones (``test/test_layers.py`` ranks them):

* ``games``: the game ẋ = f(x) + Σ g_i(x) u_i with its costs, the plant models, the basis σ.
* ``learning``: the paper's update laws (critic, least-squares gain, actor, Bellman errors),
  the drift identifier, the naive transcription, the settling meter.
* ``analysis``: offline references (coupled Riccati, known W*), policy cost, best response, ε-Nash.
* ``config``: typed, validated settings read from a ROS 2 params file.
* ``runs``: assembling and running runs (serial and batched simulators, one player's agent),
  their bounds (divergence) and the learning step check.
* ``results``: result tables, JSON and the progress line.

May import: numpy, scipy, yaml and the standard library. Nothing else of nash_cl_ros.
"""
