"""The environment: the PettingZoo ``ParallelEnv`` and what defines its episodes.

* :mod:`~pz_activetrack.envs.env`: :class:`~pz_activetrack.envs.env.ActiveTrackingEnv`, the env
  (its module docstring is the environment's description);
* :mod:`~pz_activetrack.envs.observations` and :mod:`~pz_activetrack.envs.actions`: its spaces,
  observations, info schema and action decoding;
* :mod:`~pz_activetrack.envs.tracking_error`, :mod:`~pz_activetrack.envs.rewards`: the paper's
  errors and rewards; :mod:`~pz_activetrack.envs.teams`: tracker-target assignment;
  :mod:`~pz_activetrack.envs.state`: the global state;
* :mod:`~pz_activetrack.envs.setups`: the named setups (public as ``pz_activetrack.setups``);
  :mod:`~pz_activetrack.envs.wrappers`: an agent driven by a policy;
  :mod:`~pz_activetrack.envs.gym_tracker`: the tracker alone as a Gymnasium env.
"""
