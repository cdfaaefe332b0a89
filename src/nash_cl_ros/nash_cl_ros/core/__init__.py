"""Pure numerical layer of nash_cl: numpy/scipy only, no ROS imports.

Equation names in comments refer to Kamalapurkar, Klotz & Dixon,
"Concurrent learning-based online approximate feedback-Nash equilibrium
solution of N-player nonzero-sum differential games" (shared/paper).
"""
