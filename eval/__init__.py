"""Evaluation of trackers against target setups with the paper's metrics:
``python -m eval run ...`` and ``python -m eval tables ...`` (see ``--help``).

Modules: :mod:`eval.metrics` (per-episode metrics, 95 % CIs), :mod:`eval.paper` (the
paper's Tables II-VI), :mod:`eval.baselines` (random, privileged, passive pipeline),
:mod:`eval.runner` (fixed seeds, 1..N processes), :mod:`eval.tables` (the tables).
Videos and trajectory plots are not written yet.
"""
