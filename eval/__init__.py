"""Evaluation of trackers against target policies, with the paper's metrics (work in
progress: the metrics and the paper's figures are here; the runner, the tables mode,
the baselines and the videos are not yet)."""
