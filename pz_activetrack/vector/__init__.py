"""Many envs at once, for faster sampling: one vector env, ``make_vector_env``.

* :mod:`~pz_activetrack.vector.vector_env`: :func:`~pz_activetrack.vector.vector_env.make_vector_env`,
  a Gymnasium vector env of worker processes (public as ``pz_activetrack.make_vector_env``),
  same-step autoreset;
* :mod:`~pz_activetrack.vector.worker`: a worker's loop, over the worker's arenas
  (:mod:`~pz_activetrack.vector.arenas`, their renders overlapped);
  :mod:`~pz_activetrack.vector.shared_batch`: the shared-memory layout of their results.
"""
