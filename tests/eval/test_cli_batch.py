"""The batch commands' parser: its choices match the library's, and docs/cli.md documents every command."""

import argparse
from pathlib import Path

from eval import batch, cli_batch, compare
from eval.cli import build_parser

DOC = Path(__file__).resolve().parents[2] / "docs" / "cli.md"


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def test_cli_choices_are_the_library_ones():
    assert cli_batch.BACKENDS == batch.BACKENDS
    assert cli_batch.COMPARE_BY == compare.COMPARE_BY


def test_every_command_has_a_section_with_an_example_in_docs():
    doc = DOC.read_text()
    for name, sub in _subcommands(build_parser()).items():
        nested = _subcommands(sub)
        for full in [f"{name} {n}" for n in nested] if name == "scenarios" else [name]:
            assert f"## `conplan {full}`" in doc, full
            section = doc.split(f"## `conplan {full}`", 1)[1].split("\n## ", 1)[0]
            assert f"conplan {full}" in section.split("```sh", 1)[-1], f"no example of conplan {full}"
