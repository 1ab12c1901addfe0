"""Command lines built from the config dataclasses: flags, choices from the registries,
today's flag names, and one-line usage errors with exit status 2."""

from __future__ import annotations

import os
import sys

import pytest
import tyro

from pz_activetrack.envs.setups import SETUPS
from pz_activetrack.exceptions import OutputError
from pz_activetrack.tools import home, runs
from pz_activetrack.tools.cli import (
    LOG_INTERVAL_S,
    PROGRESS_ENV,
    QUIET_ENV,
    check_writable,
    info,
    one_line,
    parse,
    progress_bar,
    removed_if_unused,
    run_main,
)
from train.__main__ import TrainCommand
from train.config import TrainConfig

pytestmark = pytest.mark.fast
COMMAND = tyro.conf.OmitArgPrefixes[TrainCommand]


def test_every_train_config_field_but_the_env_overrides_is_a_flag(capsys):
    with pytest.raises(SystemExit) as stopped:
        parse(COMMAND, ["--help"], "python -m train")
    assert stopped.value.code == 0
    help_text = capsys.readouterr().out
    for name in TrainConfig.__dataclass_fields__:
        flag = "--" + name.replace("_", "-")
        assert (flag in help_text) == (name != "env_overrides"), name
    for setup in SETUPS:  # choices come from the registry
        assert setup in help_text


def test_todays_flag_names_still_work():
    command = parse(COMMAND, ["--action-type", "continuous", "--reward", "hint", "--gamma", "0.75", "--n-envs", "2",
                              "--checkpoint-every", "64", "--no-progress", "--out", "runs/x", "--resume"],
                    "python -m train")
    assert command.config == TrainConfig(action_type="continuous", reward="hint", gamma=0.75, n_envs=2,
                                         checkpoint_every_steps=64)
    assert (command.resume, command.progress_mode(), str(command.output())) == (True, "off", "runs/x")
    assert command.budget() == {}
    assert parse(COMMAND, ["--episodes", "150"], "python -m train").budget() == {"episodes": 150}


@pytest.mark.parametrize("argv, message", [
    (["--gamma", "2"], "gamma must be in [0, 1], got 2.0"),
    (["--setup", "setup9"], "invalid choice 'setup9' for argument '--setup'"),
    (["--gamma", "x"], "Error parsing --gamma: no type matching"),
    (["--no-such-flag"], "Unrecognized options: --no-such-flag"),
])
def test_usage_errors_are_one_line_with_status_2(argv, message, capsys):
    with pytest.raises(SystemExit) as stopped:
        parse(COMMAND, argv, "python -m train")
    assert stopped.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("python -m train: error: ") and message in err


def test_one_line_keeps_the_panel_message_only():
    panel = ("╭─ Invalid choice ──────╮\n│ invalid choice 'x' for argument  │\n│ '--setup'.       │\n"
             "│ ──────────────────── │\n│ For full helptext, run prog --help │\n╰──────╯\n")
    assert one_line(panel) == "invalid choice 'x' for argument '--setup'."
    ascii_panel = ("+- Value error --+\n| bad value for  |\n| --gamma.       |\n|----------------|\n"
                   "| Got errors: x  |\n+----------------+")
    assert one_line(ascii_panel) == "bad value for --gamma."


@pytest.fixture()
def log_output(monkeypatch):
    """Default output settings, stderr not a terminal (a log)."""
    monkeypatch.delenv(PROGRESS_ENV, raising=False)
    monkeypatch.delenv(QUIET_ENV, raising=False)
    monkeypatch.setattr(sys.stderr, "isatty", lambda: False, raising=False)


def test_progress_bars_only_on_a_terminal_or_when_forced(log_output, monkeypatch):
    def shown(**kwargs) -> bool:
        bar = progress_bar(range(3), **kwargs)
        visible = not bar.disable
        bar.close()
        return visible

    assert not shown()  # a log: no bar unless asked
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    assert shown() and not shown(enabled=False)
    monkeypatch.setattr(sys.stderr, "isatty", lambda: False, raising=False)
    monkeypatch.setenv(PROGRESS_ENV, "on")
    bar = progress_bar(range(3))
    assert not bar.disable and bar.mininterval == LOG_INTERVAL_S  # forced into a log: a line now and then
    bar.close()
    monkeypatch.setenv(QUIET_ENV, "1")
    assert not shown()


def test_output_flags_hold_for_the_command_and_its_workers_only(log_output, capsys):
    seen = {}

    def body(args):
        command = parse(COMMAND, args, "python -m train")
        seen.update(progress=os.environ[PROGRESS_ENV], quiet=os.environ[QUIET_ENV], mode=command.progress_mode())
        info("said")
        return 0

    assert run_main("python -m train", body, ["--quiet"]) == 0
    assert seen == {"progress": "off", "quiet": "1", "mode": "off"} and capsys.readouterr().out == ""
    assert PROGRESS_ENV not in os.environ and QUIET_ENV not in os.environ  # restored after the command
    assert run_main("python -m train", body, ["--progress"]) == 0
    assert seen["progress"] == "on" and capsys.readouterr().out == "said\n"
    with pytest.raises(SystemExit) as stopped:
        run_main("python -m train", body, ["--progress", "--no-progress"])
    assert stopped.value.code == 2 and "exclude each other" in capsys.readouterr().err


def test_check_writable_says_why_and_creates_nothing(tmp_path):
    (tmp_path / "file").write_text("")
    assert check_writable(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    for bad, why in ((tmp_path / "file" / "out", "is not a folder"), (tmp_path / "file", "is not a folder"),
                     ("/proc/pz-activetrack/out", "cannot create files")):
        with pytest.raises(OutputError, match=why):
            check_writable(bad)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_a_folder_abandoned_before_use_is_removed_with_its_new_parents(tmp_path):
    out = tmp_path / "runs" / "x"
    with pytest.raises(RuntimeError), removed_if_unused(out, used=lambda: (out / "used").exists()):
        out.mkdir(parents=True)
        raise RuntimeError("no Vulkan device")
    assert not (tmp_path / "runs").exists()
    with pytest.raises(RuntimeError), removed_if_unused(out, used=lambda: (out / "used").exists()):
        out.mkdir(parents=True)
        (out / "used").write_text("")
        raise RuntimeError("a crash after the work began")
    assert (out / "used").exists()


def test_bare_names_resolve_to_the_shipped_trackers_and_targets(tmp_path, monkeypatch):
    for kind, name in (("trackers", "mine"), ("targets", "adv")):
        (tmp_path / kind / name).mkdir(parents=True)
        (tmp_path / kind / name / "model.zip").write_bytes(b"")
    monkeypatch.setenv(home.HOME_ENV, str(tmp_path))
    monkeypatch.chdir(tmp_path / "trackers")  # "mine" is also a folder here: a path wins
    assert home.resolve_tracker("mine") == "mine"
    monkeypatch.chdir(tmp_path)
    assert home.resolve_tracker("mine") == str(tmp_path / "trackers" / "mine")
    assert home.resolve_tracker("other") == "other" and home.resolve_tracker("random") == "random"
    assert home.resolve_target("mix:adv,constant") == f"mix:{tmp_path / 'targets' / 'adv'},constant"
    assert home.resolve_target("pkg.mod:Class") == "pkg.mod:Class" and home.resolve_target(None) is None
    assert home.shipped(tmp_path / "trackers") == ["mine"]


def test_home_defaults_to_the_checkout_and_the_installed_copy_is_read_only(monkeypatch):
    monkeypatch.delenv(home.HOME_ENV, raising=False)
    assert home.home() == home.SOURCE_ROOT == home.checkout()  # these tests run from a checkout
    monkeypatch.setattr(home, "checkout", lambda: None)
    assert home.home() == home.INSTALLED_HOME
    with pytest.raises(Exception, match=home.HOME_ENV):
        home.writable_home()


def test_the_commit_is_recorded_only_from_a_git_checkout(monkeypatch):
    monkeypatch.setattr(runs, "git_checkout", lambda: None)
    assert runs.git_commit() == f"pz-activetrack=={runs.package_versions()['pz-activetrack']}"
