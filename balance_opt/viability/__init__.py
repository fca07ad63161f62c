"""Viability bounds by optimal control: the largest pushes from which *some* admissible torque history
brings the robot back to rest, each certified by a feedback law that the 1 ms RK4 plant survives.

* :mod:`~balance_opt.viability.options`: :class:`~balance_opt.viability.options.ViabilitySearch`, the
  transcription's, the multistart's and the certificate's options;
* :mod:`~balance_opt.viability.problem`: the transcription (direct multiple shooting with RK4 on the
  symbolic model) and its solves;
* :mod:`~balance_opt.viability.tracking`: the certificate's law (a time-varying LQR about an optimal
  trajectory, then the default LQR) and its compiled closed-loop rollout with the simulator's criteria;
* :mod:`~balance_opt.viability.search`: the bounds (:func:`~balance_opt.viability.search.viability_bounds`),
  warm-started from the built-in strategies, and their results.
"""
