"""Many envs at once, for faster sampling.

* :mod:`~pz_activetrack.vector.arenas`: :class:`~pz_activetrack.vector.arenas.VectorTrackingEnv`,
  N arenas in one process, their renders overlapped;
* :mod:`~pz_activetrack.vector.vector_env`: :func:`~pz_activetrack.vector.vector_env.make_vector_env`,
  a Gymnasium vector env of worker processes (public as ``pz_activetrack.make_vector_env``);
* :mod:`~pz_activetrack.vector.worker`: a worker's loop; :mod:`~pz_activetrack.vector.shared_batch`:
  the shared-memory layout of their results.
"""
