"""`blocksim blocks TYPE`: whole sentences for every type, wrapped between words, each default
said once."""

import inspect
import re

import pytest
from click.testing import CliRunner

from blocksim.cli import main
from blocksim.library import CATALOGUE

HEADS = ("  inputs:   ", "  outputs:  ", "  equation: ")


def entries(text: str) -> dict[str, str]:
    """Each entry of the description (a head and its wrapped lines) unwrapped to one line."""
    found, key = {}, None
    for line in text.splitlines():
        head = next((h for h in HEADS if line.startswith(h)), None)
        param = re.match(r"    (\w+) +", line)
        if head:
            key, rest = head.strip(), line[len(head):]
        elif param and not line.startswith(" " * 15):
            key, rest = param.group(1), line[param.end():]
        elif line.startswith(" " * 12) and key:
            found[key] += " " + line.strip()
            continue
        else:
            key = None
            continue
        found[key] = rest
    return found


def ports_paragraph(cls) -> str:
    doc = inspect.getdoc(cls)
    start = doc.index("Ports:")
    paragraph = doc[start:].split("\n\n")[0]
    return " ".join(paragraph.split())


@pytest.mark.parametrize("name", sorted(CATALOGUE))
def test_every_type_prints_whole_sentences_wrapped_between_words(name):
    result = CliRunner().invoke(main, ["blocks", name])
    assert result.exit_code == 0
    cls = CATALOGUE[name]
    text = result.output
    assert all(len(line) <= 100 or " " not in line.strip() for line in text.splitlines())
    found = entries(text)
    ports = ports_paragraph(cls)
    # unwrapped, each entry is exactly its source: no word cut, no sentence cut short
    assert f"Ports: {found['inputs:']} -> {found['outputs:']}" == ports.rstrip(".")
    assert found["equation:"] == cls.equation
    for param in cls.params:
        entry = found[param.name]
        assert entry.startswith(param.doc)
        assert entry.count("(default") <= 1 and entry.count("(") == entry.count(")")


def test_a_default_the_text_gives_is_not_said_again():
    text = CliRunner().invoke(main, ["blocks", "RobotKinematics"]).output
    assert "    q0         initial joint positions (default zeros)\n" in text
    assert "(default None)" not in text
