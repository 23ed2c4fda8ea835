"""Every subcommand's --help says what it does and shows an example."""
import re

import pytest

from pipeline import cli


def _subcommands():
    parser = cli._parser()
    action = next(a for a in parser._actions if a.dest == "command")
    return action.choices


@pytest.mark.parametrize("name", sorted(_subcommands()))
def test_every_subcommand_help_has_a_description_and_an_example(name):
    text = _subcommands()[name].format_help()
    usage, _, rest = text.partition("\n\n")
    assert rest.strip() and not rest.lstrip().startswith(("positional", "options")), text
    assert re.search(rf"examples:\n  python -m pipeline {name}\b", text), text
