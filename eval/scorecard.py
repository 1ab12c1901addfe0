"""Score cards of the benchmark: per-step records to per-episode and per-level metrics,
aggregates across levels, the card's files, and the checks that make two cards comparable.

Per episode (from one :class:`StepRecord` per control step):

* tracked steps: steps with the target in view (``target_pixels >= max(1, lost_min_pixels)``)
  and ``|d - 0.2 m| <= TRACKING_BAND_M``; the **tracking rate** is their number over
  ``max_cycles``, so the steps an episode did not reach (the target was lost) count as not
  tracked;
* collided: the tracker touched an obstacle, a wall or another robot at some step
  (:func:`contact_kind` names what it touched); collision steps: how many steps it did.

Per level: success, collision and lost rates with 95 % Wilson intervals (inside [0, 1]
at a rate of 0 or 1), means of the tracking rate, distance and angle errors and steps per
episode with 95 % Student-t intervals over episodes (the tracking rate's clipped to [0, 1]).

Across levels, with ``rliable``: the IQM and the mean of the per-episode tracking rate
(a score in [0, 1] that needs no reference trackers to normalise it) over all episodes of
all levels, with stratified-bootstrap 95 % CIs (episodes resampled within each level), the
mean success rate, the performance profile, and the probability of improvement of one
card over another (:func:`compare`).
"""

from __future__ import annotations

import contextlib
import json
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from rliable import library as rly
from rliable import metrics as rly_metrics
from rliable import plot_utils

from pz_activetrack.exceptions import ConfigError, RunNotFoundError
from pz_activetrack.tools.atomic import atomic_output, write_json_atomic, write_text_atomic

from .metrics import mean_ci95_t, wilson_ci95
from .protocol import (
    BOOTSTRAP_REPS,
    BOOTSTRAP_SEED,
    POI_BOOTSTRAP_REPS,
    PROFILE_TAUS,
    PROTOCOL_VERSION,
    TRACKING_BAND_M,
)

CARD_FILE = "scorecard.json"
PROFILE_PNG = "performance_profile.png"
AGGREGATES_PNG = "aggregates.png"
SCORE = "tracking_rate"


@dataclass(frozen=True)
class StepRecord:
    """What the benchmark keeps of one control step of the tracker."""

    target_pixels: int
    distance_error_m: float
    angle_error_rad: float
    contacts: tuple[str, ...] = ()  # kinds of what the tracker touches (contact_kind), sorted


def contact_kind(name: str, robots) -> str | None:
    """What an entity the tracker touches is: ``"robot"`` (target, distractor, other
    tracker), ``"wall"``, ``"obstacle"``, ``"other"``; None for the floor, which the
    robots ride on and never count as a collision."""
    if name == "floor":
        return None
    if name in robots:
        return "robot"
    if name.startswith("wall"):
        return "wall"
    if name.startswith("obstacle"):
        return "obstacle"
    return "other"


def episode_scores(records: list[StepRecord], max_cycles: int, lost_min_pixels: int,
                   band_m: float = TRACKING_BAND_M) -> dict:
    """The benchmark's per-episode metrics of the module docstring."""
    if not records or max_cycles < len(records):
        raise ValueError(f"an episode has 1 to max_cycles ({max_cycles}) steps, got {len(records)}")
    in_view = max(1, lost_min_pixels)
    tracked = sum(r.target_pixels >= in_view and r.distance_error_m <= band_m for r in records)
    touching = [r for r in records if r.contacts]
    return {"tracked_steps": int(tracked), "tracking_rate": tracked / max_cycles, "collided": bool(touching),
            "collision_steps": len(touching), "collided_with": sorted({k for r in touching for k in r.contacts})}


def _interval(values, low: float = 0.0, high: float | None = None) -> tuple[float, list[float] | None]:
    mean, half = mean_ci95_t(values)
    if half is None:
        return mean, None
    upper = mean + half if high is None else min(high, mean + half)
    return mean, [max(low, mean - half), upper]


def level_metrics(episodes: list[dict], max_cycles: int | None = None) -> dict:
    """Rates with Wilson intervals and means with t intervals over a level's episodes (the
    tracking rate's clipped to [0, 1], the steps' to ``max_cycles``)."""
    n = len(episodes)
    if n == 0:
        raise ValueError("a level needs at least one episode")
    out: dict = {"episodes": n}
    for key, name in (("success", "success_rate"), ("collided", "collision_rate"), ("lost", "lost_rate")):
        k = sum(bool(e[key]) for e in episodes)
        out[name], out[name + "_ci95"] = k / n, list(wilson_ci95(k, n))
    for key, name, high in ((SCORE, SCORE, 1.0), ("distance_error_m", "distance_error_m", None),
                            ("angle_error_rad", "angle_error_rad", None), ("steps", "steps_per_episode", max_cycles)):
        out[name], out[name + "_ci95"] = _interval([float(e[key]) for e in episodes], high=high)
    return out


def score_matrix(card: dict, key: str = SCORE) -> np.ndarray:
    """Episodes x levels: each level's per-episode ``key``, in seed order."""
    return np.array([[float(e[key]) for e in level["per_episode"]] for level in card["levels"]]).T


@contextlib.contextmanager
def _seeded_bootstrap() -> Iterator[np.random.RandomState]:
    """The bootstrap's generator, for reproducible intervals. rliable hands it to arch as
    ``random_state``, which arch 7 warns is deprecated; the warning is meant for rliable."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="random_state is deprecated", category=FutureWarning)
        yield np.random.RandomState(BOOTSTRAP_SEED)


def _bootstrap(matrix: np.ndarray, func) -> tuple[np.ndarray, np.ndarray]:
    with _seeded_bootstrap() as generator:
        points, intervals = rly.get_interval_estimates({"x": matrix}, func, reps=BOOTSTRAP_REPS,
                                                       random_state=generator)
    return np.atleast_1d(points["x"]), np.atleast_2d(np.asarray(intervals["x"]).reshape(2, -1))


def aggregates(card: dict) -> dict:
    """IQM and mean of the tracking rate, mean success rate, each with its stratified-bootstrap 95 % CI."""
    points, cis = _bootstrap(score_matrix(card), lambda x: np.array([rly_metrics.aggregate_iqm(x),
                                                                      rly_metrics.aggregate_mean(x)]))
    success, success_ci = _bootstrap(score_matrix(card, "success").astype(float),
                                     lambda x: np.array([rly_metrics.aggregate_mean(x)]))
    return {"score": SCORE, "iqm": float(points[0]), "iqm_ci95": cis[:, 0].tolist(), "mean": float(points[1]),
            "mean_ci95": cis[:, 1].tolist(), "success_rate_mean": float(success[0]),
            "success_rate_mean_ci95": success_ci[:, 0].tolist()}


def build_card(tracker: dict, protocol: dict, levels: list[dict], quick: bool, deviations: list[str],
               environment: dict) -> dict:
    """The score card: ``levels`` are dicts with ``name``, ``setup``, ``target``, ``target_digest``,
    ``max_cycles`` and ``per_episode`` (what :mod:`eval.benchmark` plays), metrics added here."""
    card = {"protocol": PROTOCOL_VERSION, "quick": bool(quick), "deviations": list(deviations),
            "tracker": tracker, "seeds": {k: protocol["seeds"][k] for k in ("start", "stop")},
            "definition": protocol, "environment": environment,
            "levels": [{**level, "metrics": level_metrics(level["per_episode"], level.get("max_cycles"))}
                       for level in levels]}
    card["aggregates"] = aggregates(card)
    return card


def load_card(path: str | Path) -> tuple[str, dict]:
    """(where it came from, the card) of a score-card folder or ``scorecard.json``."""
    path = Path(path)
    file = path / CARD_FILE if path.is_dir() else path
    if not file.is_file():
        raise RunNotFoundError(f"{path}: no score card here (a folder with {CARD_FILE}, or that file)")
    try:
        card = json.loads(file.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{file} is not valid JSON ({exc}); pass a {CARD_FILE} of python -m eval benchmark") from None
    if not isinstance(card, dict) or "protocol" not in card or "levels" not in card:
        raise ConfigError(f"{file} is not a score card (no 'protocol' and 'levels'); pass a {CARD_FILE} of "
                          "python -m eval benchmark")
    return str(file), card


def _level_key(level: dict) -> tuple:
    return level["name"], level["setup"], level.get("target_digest"), level.get("max_cycles")


def check_comparable(cards: list[tuple[str, dict]]) -> None:
    """Raise :class:`ConfigError` unless every card is a full run of this protocol version on
    the same seeds and levels."""
    for source, card in cards:
        if card["protocol"] != PROTOCOL_VERSION:
            raise ConfigError(f"{source} was measured under protocol {card['protocol']!r}, not {PROTOCOL_VERSION!r}; "
                              "score the tracker again with python -m eval benchmark")
        if card.get("quick"):
            raise ConfigError(f"{source} is a --quick score card (development only); score the tracker without "
                              "--quick to compare it")
        if card.get("deviations"):
            raise ConfigError(f"{source} deviates from protocol {PROTOCOL_VERSION} ({'; '.join(card['deviations'])}); "
                              "score the tracker with python -m eval benchmark to compare it")
    first_source, first = cards[0]
    for source, card in cards[1:]:
        if card["seeds"] != first["seeds"]:
            raise ConfigError(f"{source} and {first_source} were played on other seeds ({_seeds(card)} vs "
                              f"{_seeds(first)}); compare cards made with the same --episodes")
        if [_level_key(v) for v in card["levels"]] != [_level_key(v) for v in first["levels"]]:
            names = [v["name"] for v in card["levels"]]
            raise ConfigError(f"{source} and {first_source} were played on other levels or target models ({names} vs "
                              f"{[v['name'] for v in first['levels']]}); score both with the same shipped targets")


def _seeds(card: dict) -> str:
    return f"{card['seeds']['start']}-{card['seeds']['stop'] - 1}"


def compare(a: tuple[str, dict], b: tuple[str, dict]) -> dict:
    """The probability that an episode of A's tracker tracks better than B's on a random level
    (rliable's probability of improvement on the tracking rate), with its bootstrap 95 % CI."""
    check_comparable([a, b])
    with _seeded_bootstrap() as generator:
        points, intervals = rly.get_interval_estimates({"ab": [score_matrix(a[1]), score_matrix(b[1])]},
                                                       rly_metrics.probability_of_improvement, reps=POI_BOOTSTRAP_REPS,
                                                       random_state=generator)
    return {"protocol": PROTOCOL_VERSION, "a": a[0], "b": b[0], "a_tracker": a[1]["tracker"]["name"],
            "b_tracker": b[1]["tracker"]["name"], "score": SCORE,
            "probability_of_improvement": float(np.squeeze(points["ab"])),
            "probability_of_improvement_ci95": np.asarray(intervals["ab"]).reshape(-1).tolist(),
            "a_aggregates": a[1]["aggregates"], "b_aggregates": b[1]["aggregates"]}


def _savefig(fig: Figure, path: Path) -> None:
    FigureCanvasAgg(fig)
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png", bbox_inches="tight")


def plot_profiles(cards: list[dict], path: Path) -> None:
    """Performance profiles: the share of episodes (all levels) with a tracking rate above
    tau, per tracker, with stratified-bootstrap 95 % bands."""
    taus = np.linspace(0.0, 1.0, PROFILE_TAUS)
    profiles, bands = {}, {}
    for card in cards:
        name = card["tracker"]["name"]
        points, cis = _bootstrap(score_matrix(card), lambda x: rly.score_distributions(x, taus))
        profiles[name], bands[name] = points, cis
    fig = Figure(figsize=(9.5, max(4.0, 0.2 * len(cards))), dpi=100)
    ax = fig.add_subplot(111)
    # the colour-blind palette has 10 colours: past ten trackers they repeat, so the line style changes
    styles = {name: ("solid", "dashed", "dotted")[i // 10 % 3] for i, name in enumerate(profiles)}
    plot_utils.plot_performance_profiles(profiles, taus, performance_profile_cis=bands, ax=ax,
                                         xlabel=r"tracking rate $\tau$", linestyles=styles,
                                         ylabel=r"episodes with tracking rate $> \tau$")
    ax.legend(loc="center left", bbox_to_anchor=(1.02, 0.5), fontsize=8, frameon=False)
    _savefig(fig, path)


def plot_aggregates(cards: list[dict], path: Path) -> None:
    """IQM and mean tracking rate of each card with their 95 % CIs."""
    fig = Figure(figsize=(8, 0.6 + 0.45 * len(cards)), dpi=100)
    names = [card["tracker"]["name"] for card in cards]
    for i, key in enumerate(("iqm", "mean")):
        ax = fig.add_subplot(1, 2, i + 1)
        values = np.array([card["aggregates"][key] for card in cards])
        cis = np.array([card["aggregates"][key + "_ci95"] for card in cards]).reshape(-1, 2)
        y = np.arange(len(cards))
        ax.barh(y, cis[:, 1] - cis[:, 0], left=cis[:, 0], height=0.6, alpha=0.4, color="tab:blue")
        ax.plot(values, y, "ko", ms=5)
        ax.set_yticks(y, names if i == 0 else [""] * len(cards))
        ax.set_xlim(0, 1)
        ax.set_xlabel(f"{key.upper() if key == 'iqm' else key} tracking rate")
        ax.invert_yaxis()
    _savefig(fig, path)


def _rate(metrics: dict, key: str, digits: int = 2) -> str:
    ci = metrics.get(key + "_ci95")
    value = f"{metrics[key]:.{digits}f}"
    return value if ci is None else f"{value} [{ci[0]:.{digits}f}, {ci[1]:.{digits}f}]"


def to_markdown(card: dict) -> str:
    """The card as Markdown: the aggregates, one row per level, the plots."""
    t, agg = card["tracker"], card["aggregates"]
    flags = " **(--quick: development only, not comparable)**" if card["quick"] else ""
    flags += f" **(deviations: {'; '.join(card['deviations'])})**" if card["deviations"] else ""
    lines = [f"# Score card: {t['name']}", "",
             f"Protocol {card['protocol']}{flags}; {card['levels'][0]['metrics']['episodes']} episodes per level, "
             f"seeds {_seeds(card)}; tracker `{t['spec']}` ({t['kind']}, {t['action_type']} actions), digest "
             f"`{t['digest']}`.", "",
             f"**Tracking rate: IQM {_rate(agg, 'iqm')}, mean {_rate(agg, 'mean')}**; mean success rate "
             f"{_rate(agg, 'success_rate_mean')} (stratified-bootstrap 95 % CIs).", "",
             "| level | setup | target | success rate | tracking rate | collision rate | distance error (m) | "
             "angle error (rad) | steps |", "|---|---|---|---|---|---|---|---|---|"]
    for level in card["levels"]:
        m = level["metrics"]
        lines.append(f"| {level['name']} | {level['setup']} | {level['target_label']} | {_rate(m, 'success_rate')} | "
                     f"{_rate(m, SCORE)} | {_rate(m, 'collision_rate')} | {_rate(m, 'distance_error_m', 3)} | "
                     f"{_rate(m, 'angle_error_rad', 3)} | {_rate(m, 'steps_per_episode', 0)} |")
    lines += ["", "Rates: 95 % Wilson intervals; means: 95 % Student-t intervals over episodes. Definitions: "
              "docs/benchmark.md.", "", f"![performance profile]({PROFILE_PNG})", "",
              f"![aggregates]({AGGREGATES_PNG})", ""]
    return "\n".join(lines)


def write_card(card: dict, out: Path) -> None:
    """``OUT/scorecard.json``, ``scorecard.md`` and the two plots."""
    plot_profiles([card], out / PROFILE_PNG)
    plot_aggregates([card], out / AGGREGATES_PNG)
    write_json_atomic(out / CARD_FILE, card)
    write_text_atomic(out / "scorecard.md", to_markdown(card))


def leaderboard(cards: list[tuple[str, dict]], out: Path, expected: tuple[str, ...] = (),
                command: str | None = None) -> str:
    """Markdown table of comparable score cards, best IQM first (ties: best mean), with the aggregate and
    profile plots beside ``out`` (``<stem>_aggregates.png``, ``<stem>_profile.png``); written to ``out``.
    ``expected``: the trackers the board is meant to have, those without a card listed as not
    scored yet; ``command``: what made the page, shown on it."""
    if not cards:
        raise ConfigError("a leaderboard needs at least one score card")
    check_comparable(cards)
    # IQM first (rliable's headline); it reaches 1 for every tracker that keeps the target in
    # most episodes, so the mean breaks its ties
    ranked = sorted(cards, key=lambda c: (-c[1]["aggregates"]["iqm"], -c[1]["aggregates"]["mean"]))
    aggregates_png, profile_png = out.with_name(f"{out.stem}_aggregates.png"), out.with_name(f"{out.stem}_profile.png")
    first = ranked[0][1]
    levels = [level["name"] for level in first["levels"]]
    lines = ["# Leaderboard", "",
             f"Protocol {PROTOCOL_VERSION}: {first['levels'][0]['metrics']['episodes']} episodes per level, seeds "
             f"{_seeds(first)}. Score: the tracking rate (docs/benchmark.md); IQM and mean over every episode of "
             "every level with stratified-bootstrap 95 % CIs; one column per level: its mean tracking rate.", "",
             *([f"Made by `{command}`.", ""] if command else []),
             "| rank | tracker | digest | IQM | mean | success rate | " + " | ".join(levels) + " |",
             "|---|---|---|---|---|---|" + "---|" * len(levels)]
    for rank, (_, card) in enumerate(ranked, 1):
        agg, t = card["aggregates"], card["tracker"]
        cells = [f"{level['metrics'][SCORE]:.2f}" for level in card["levels"]]
        lines.append(f"| {rank} | {t['name']} | `{t['digest'][:19]}` | {_rate(agg, 'iqm')} | {_rate(agg, 'mean')} | "
                     f"{agg['success_rate_mean']:.2f} | " + " | ".join(cells) + " |")
    # a card is known by its name, its spec or the spec's folder name (a baseline's name carries its
    # action type, "privileged (continuous)"; a shipped tracker's spec is its folder)
    scored = {key for _, card in cards for key in (card["tracker"]["name"], card["tracker"]["spec"],
                                                    Path(card["tracker"]["spec"]).name)}
    missing = [name for name in expected if name not in scored]
    if missing:
        lines += ["", f"Not scored yet at the full protocol: {', '.join(f'`{name}`' for name in missing)}."]
    lines += ["", f"![aggregates]({aggregates_png.name})", "", f"![performance profiles]({profile_png.name})", ""]
    text = "\n".join(lines)
    plot_aggregates([c for _, c in ranked], aggregates_png)
    plot_profiles([c for _, c in ranked], profile_png)
    write_text_atomic(out, text)
    return text
