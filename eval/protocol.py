"""The benchmark's protocol, versioned: what a score card is measured on.

Protocol ``v1`` fixes

* the levels: the paper's three setups (:data:`pz_activetrack.envs.setups.PAPER_SETUPS`), every
  test level of the ladder (:data:`pz_activetrack.envs.setups.LADDER`), and one column per
  learned target of :data:`LEARNED_TARGETS` (folders of the home's ``targets/`` holding a model
  or a parametrised policy), played in the test split of the setup its ``config.json`` names
  (``"setup"``, default ``setup1``);
* the episodes: :data:`EPISODES` per level, each level on the same seeds, the setups'
  own episode length (1000 steps); ``--quick`` plays :data:`QUICK_EPISODES` and is marked
  as such, so a development run never passes for a measurement;
* the seeds: the evaluation seeds ``EVAL_SEED_START + i`` (:func:`protocol_seeds`), held
  out: no seed range of :data:`RESERVED_SEED_RANGES` (training, validation) meets them;
* deterministic tracker actions (learned trackers and torch exports act on their policy's
  mean or arg-max; the random baseline is seeded by the episode's seed);
* the metrics of :mod:`eval.scorecard`, with the tracking band :data:`TRACKING_BAND_M`
  and the contact tolerance :data:`CONTACT_TOLERANCE_M`.

Anything that changes what these numbers mean gets a new version: score cards of another
version are refused by ``eval compare`` and ``eval leaderboard``.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

from pz_activetrack.envs.setups import LADDER, PAPER_SETUPS, SETUPS
from pz_activetrack.exceptions import ConfigError
from pz_activetrack.policies.export_files import TORCH_EXPORT_FILE
from pz_activetrack.tools import home

from .runner import EVAL_SEED_START, VALIDATION_SEED_START

PROTOCOL_VERSION = "v1"
EPISODES = 100  # per level
QUICK_EPISODES = 3  # per level, for development (--quick)
TRACKING_BAND_M = 0.1  # a step is tracked when |d - 0.2 m| <= this and the target is in view
CONTACT_TOLERANCE_M = 1e-3  # a contact closer than this counts (World.touching's tolerance)
BOOTSTRAP_REPS = 2000  # stratified bootstrap replications of the aggregates' CIs
POI_BOOTSTRAP_REPS = 1000  # of the probability of improvement (a Mann-Whitney U test per level and replication)
BOOTSTRAP_SEED = 0  # the bootstrap's generator: a card's intervals are reproducible
PROFILE_TAUS = 51  # thresholds 0, 0.02, ..., 1 of the performance profile


@dataclass(frozen=True)
class SeedRange:
    """Episode seeds ``start <= seed < stop`` and who uses them."""

    name: str
    start: int
    stop: int
    used_by: str

    def overlaps(self, other: SeedRange) -> bool:
        return self.start < other.stop and other.start < self.stop


# The learned targets that are levels of v1, by folder name in the home's targets/: the adversaries
# shipped for evaluation (docs/adversarial.md), one per world they were trained in. The list is
# fixed, so that a score card's levels do not depend on what else targets/ holds (the arms race's
# round targets, a researcher's own): a target joins the protocol with a new version.
LEARNED_TARGETS = ("adversary_discrete_negative", "crowd_adversary", "obstacles_adversary")

# Recorded datasets' episodes (python -m eval record) start here: above the evaluation seeds,
# so that no dataset episode is one a tracker trained on it is later scored on.
DATASET_SEED_START = 2_000_000

# Every seed range the code uses to reset an env, other than the evaluation's. A training
# seeds only the first reset of each env copy (seed + copy index); its later episodes go
# on with the env's own generator, so they reuse no reset seed at all.
RESERVED_SEED_RANGES = (
    SeedRange("training", 0, VALIDATION_SEED_START,
              "python -m train --seed (default 0) + the env copy's index at the first reset; experiments.seeds "
              "(seeds 0, 1, 2); experiments.adversary (seed + 1000 r for round r's target, + 1 for its tracker); "
              "experiments.exploit (EXPLOIT_SEED 1000); experiments.escape_search (20000 + the episode's index in the "
              "search); python -m train.imitation (IMITATION_SEED_START 300000 + the episode's index in the run)"),
    SeedRange("validation", VALIDATION_SEED_START, EVAL_SEED_START,
              "eval.runner.VALIDATION_SEED_START: experiments.sweep's validation episodes, the visual baselines' "
              "image scale (500000-500014)"),
    SeedRange("datasets", DATASET_SEED_START, 2 * DATASET_SEED_START,
              "python -m eval record's default seeds (DATASET_SEED_START + i)"),
)


def protocol_seeds(episodes: int = EPISODES) -> SeedRange:
    """The seeds of ``episodes`` episodes per level, checked to meet no reserved range."""
    if episodes < 1:
        raise ConfigError(f"a benchmark needs at least one episode per level, got {episodes}")
    seeds = SeedRange("evaluation", EVAL_SEED_START, EVAL_SEED_START + episodes,
                      f"the benchmark protocol {PROTOCOL_VERSION} (and python -m eval run / tables / matrix)")
    clash = [r.name for r in RESERVED_SEED_RANGES if r.overlaps(seeds)]
    if clash:
        raise ConfigError(f"{episodes} episodes would play seeds {seeds.start}-{seeds.stop - 1}, which meet the "
                          f"{clash} seeds; play fewer episodes")
    return seeds


@dataclass(frozen=True)
class Level:
    """One column of the score card: a setup's world with its own target, or a learned target in it."""

    name: str
    setup: str
    target: str | None = None  # a target spec (a shipped target's folder); None: the setup's scripted one

    def as_dict(self) -> dict:
        """The level as results record it: a shipped target by its path in the home."""
        return {**asdict(self), "target": home.portable(self.target)}


def learned_target_levels(folder: Path, names: tuple[str, ...] = LEARNED_TARGETS) -> list[Level]:
    """One level per target of ``names``, each a sub-folder of ``folder`` holding a target
    (``model.zip``, a torch export, or a ``config.json`` naming a parametrised ``"policy"``),
    in the test split of the setup its ``config.json`` names (``setup1`` without one).
    Other sub-folders are not levels; a missing target is an error."""
    levels = []
    for name in names:
        sub = folder / name
        config = sub / "config.json"
        data = {}
        if config.is_file():
            try:
                data = json.loads(config.read_text())
            except (UnicodeDecodeError, json.JSONDecodeError) as exc:
                raise ConfigError(f"{config} is not valid JSON ({exc}); restore the shipped target") from None
        data = data if isinstance(data, dict) else {}
        if not ((sub / "model.zip").is_file() or (sub / TORCH_EXPORT_FILE).is_file() or "policy" in data):
            raise ConfigError(f"protocol {PROTOCOL_VERSION} plays the learned target {name!r}, and {sub} holds none "
                              f"(no model.zip, policy.pt or parametrised policy); restore the shipped target")
        setup = data.get("setup", "setup1")
        if setup not in SETUPS:
            raise ConfigError(f"{config}: the target's setup {setup!r} is not one of {sorted(SETUPS)}")
        levels.append(Level(sub.name, test_level(setup), str(sub)))
    return levels


def test_level(setup: str) -> str:
    """The held-out counterpart of a training level (``crowd_train`` -> ``crowd_test``): a
    target trained on a level's training split is scored on its test split."""
    if setup.endswith("_train") and setup.removesuffix("_train") + "_test" in SETUPS:
        return setup.removesuffix("_train") + "_test"
    return setup


def protocol_levels(targets_dir: Path | None = None, names: tuple[str, ...] = LEARNED_TARGETS) -> list[Level]:
    """The protocol's levels: the paper's setups, the ladder's test levels, the learned
    targets ``names`` (folders of ``targets_dir``, default the home's)."""
    fixed = [Level(name, name) for name in (*PAPER_SETUPS, *LADDER)]
    learned = learned_target_levels(targets_dir or home.targets_dir(), names)
    taken = {level.name for level in fixed}
    clash = [level.name for level in learned if level.name in taken]
    if clash:
        raise ConfigError(f"shipped targets {clash} are named like setups; rename their folders")
    return [*fixed, *learned]


def definition(episodes: int) -> dict:
    """What a score card records of the protocol it was measured under."""
    seeds = protocol_seeds(episodes)
    return {
        "version": PROTOCOL_VERSION,
        "episodes_per_level": episodes,
        "seeds": {"start": seeds.start, "stop": seeds.stop, "disjoint_from": [asdict(r) for r in
                                                                              RESERVED_SEED_RANGES]},
        "deterministic_actions": True,
        "tracking_band_m": TRACKING_BAND_M,
        "contact_tolerance_m": CONTACT_TOLERANCE_M,
        "score": "tracking_rate",
        "bootstrap": {"reps": BOOTSTRAP_REPS, "probability_of_improvement_reps": POI_BOOTSTRAP_REPS,
                      "seed": BOOTSTRAP_SEED, "method": "stratified (episodes within levels), percentile"},
    }
