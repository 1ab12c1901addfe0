"""The paper's evaluation figures (Tables II-VI), carried into the project.

Source: "Temporal Difference Rewards for End-to-end Vision-based Active Robot Tracking
using Deep Reinforcement Learning", Sec. III, Tables II-VI (Webots, e-puck robots).
Each row is (mean distance error in metres, mean control steps per episode, max 1000).
The paper gives no discrete-agent table for the obstacle setup.
"""

from __future__ import annotations

CITATION = ("Temporal Difference Rewards for End-to-end Vision-based Active Robot Tracking using Deep "
            "Reinforcement Learning, Sec. III, Tables II-VI")

# table id -> (setup, action type, {reward: (distance error m, steps per episode)})
PAPER_TABLES: dict[str, tuple[str, str, dict[str, tuple[float, float]]]] = {
    "II": ("setup1", "discrete", {"negative": (0.014, 1000), "hint": (0.054, 969), "td": (0.009, 969)}),
    "III": ("setup1", "continuous", {"negative": (0.02, 954), "hint": (0.03, 966), "td": (0.01, 1000)}),
    "IV": ("setup2", "discrete", {"negative": (0.016, 985), "hint": (0.035, 1000), "td": (0.007, 1000)}),
    "V": ("setup2", "continuous", {"negative": (0.014, 1000), "hint": (0.030, 974), "td": (0.006, 1000)}),
    "VI": ("obstacles", "continuous", {"negative": (0.037, 961), "hint": (0.072, 853), "td": (0.007, 965)}),
}


def paper_row(setup: str, action_type: str, reward: str) -> tuple[float, float] | None:
    """The paper's (distance error, steps) for a setup/action type/reward, or None."""
    for table_setup, table_action, rows in PAPER_TABLES.values():
        if (table_setup, table_action) == (setup, action_type):
            return rows.get(reward)
    return None
