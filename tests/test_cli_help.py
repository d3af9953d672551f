"""Every command's help: an Examples section whose commands parse, no type label on flags,
the registered arbitrators listed where arbitrators are chosen."""

import re
import shlex

import pytest
import typer
from typer.testing import CliRunner

from modarb.arbitration import ARBITRATORS
from modarb.cli import app

runner = CliRunner()
COMMANDS = sorted(typer.main.get_command(app).commands)


def help_of(*args: str) -> str:
    result = runner.invoke(app, [*args, "--help"], env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    return result.output


def examples(command: str) -> list[list[str]]:
    doc = typer.main.get_command(app).commands[command].help or ""
    assert "**Examples**" in doc, f"{command} has no Examples section"
    found = re.findall(r"`modarb ([^`]+)`", doc.split("**Examples**")[1])
    assert found, command
    return [shlex.split(e) for e in found]


def test_every_command_is_listed():
    assert len(COMMANDS) >= 15 and {"sweep", "reproduce", "train", "play"} <= set(COMMANDS)


@pytest.mark.parametrize("command", COMMANDS)
def test_examples_name_real_options(command):
    for args in examples(command):
        assert args[0] == command
        # Unknown options fail while parsing, before --help (eager) would print.
        result = runner.invoke(app, [*args, "--help"])
        assert result.exit_code == 0, (args, result.output)


@pytest.mark.parametrize("command", COMMANDS)
def test_flags_show_no_type(command):
    text = help_of(command)
    assert "<bool>" not in text
    assert "Examples" in text


def test_root_help_offers_completion():
    text = help_of()
    assert "--install-completion" in text and "<bool>" not in text


@pytest.mark.parametrize("command", ["sweep", "optimal-gap", "refine-study", "play", "replay"])
def test_arbitrator_choices_are_listed(command):
    text = " ".join(help_of(command).split())
    assert all(name in text for name in ARBITRATORS)
