"""Every ``senmp …`` command line of README.md and docs/*.md agrees with the real argument
parser, including the blocks that never run (``no-run``, ``slow``) and inline code spans.

- every option a command line names is an option of its subcommand (``--from-run`` is not);
  an inline span may name the subcommand without ``senmp`` (``run --from``);
- a command of a code block without placeholders (``FILE``, ``RUN_DIR``, ``$s``, ``…``,
  ``[…]``) parses as written, values included;
- a synopsis — a line ``senmp CMD … [--option …]`` (in a code block with its indented
  continuation lines, or an inline span) — lists every option of the subcommand; an example
  that shows only some options writes them without brackets.

The parser is built with :func:`senmp.cli.build_parser`; nothing is run.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import re
import shlex
from dataclasses import dataclass
from pathlib import Path

import pytest

from senmp.cli import build_parser
from test_docs import DOCS, ROOT, blocks

PARSER = build_parser()
SHELL_STOP = {"&", "&&", "|", "||", ";", ">", ">>", "2>", "2>&1"}
PLACEHOLDER = re.compile(r"^[A-Z][A-Z0-9_]*(\.\.\.|…)?$|[\[\]…$<>{}]|\.\.\.")


@dataclass(frozen=True)
class Command:
    where: str
    text: str
    kind: str  # "block", "synopsis" or "inline"


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


SUBCOMMANDS = _subcommands(PARSER)
INLINE = re.compile(r"(?<!`)`((?:senmp|" + "|".join(map(re.escape, SUBCOMMANDS))
                    + r")(?: [^`]*)?)`(?!`)")


def _where(path: Path, line: int) -> str:
    return f"{path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}:{line}"


def commands(path: Path, text: str | None = None) -> list[Command]:
    """The ``senmp`` command lines of a Markdown file: code-block lines (backslash and
    synopsis continuations joined) and inline code spans."""
    text = path.read_text() if text is None else text
    found: list[Command] = []
    for block in blocks(path, text):
        lines = block.code.splitlines()
        i = 0
        while i < len(lines):
            line = lines[i].strip()
            start = block.line + 1 + i
            line = line[2:] if line.startswith("$ ") else line
            i += 1
            if not line.startswith("senmp "):
                continue
            while line.endswith("\\") and i < len(lines):
                line, i = line[:-1] + " " + lines[i].strip(), i + 1
            synopsis = "[-" in line
            while synopsis and i < len(lines) and lines[i][:1].isspace() \
                    and lines[i].lstrip().startswith("["):
                line, i = line + " " + lines[i].strip(), i + 1
            found.append(Command(_where(path, start), line, "synopsis" if synopsis else "block"))
    fence = False
    for n, line in enumerate(text.splitlines(), 1):
        if line.lstrip().startswith(("```", "~~~")):
            fence = not fence
            continue
        if not fence:
            for m in INLINE.finditer(line):
                span = m.group(1)
                if not span.startswith("senmp"):
                    if " -" not in span:
                        continue  # a subcommand's name in prose ("plot writes …")
                    span = "senmp " + span
                found.append(Command(_where(path, n), span,
                                     "synopsis" if "[-" in span else "inline"))
    return found


def _tokens(cmd: Command) -> list[str]:
    tokens = shlex.split(cmd.text, comments=True) if cmd.kind != "synopsis" else cmd.text.split()
    for k, token in enumerate(tokens):
        if token in SHELL_STOP:
            return tokens[1:k]
    return tokens[1:]


def _subparser(tokens: list[str]) -> tuple[argparse.ArgumentParser, list[str], str]:
    """The (sub)parser the tokens address, the tokens after its name, and its name."""
    parser, name, rest = PARSER, "senmp", tokens
    while rest and rest[0] in _subcommands(parser):
        parser, name, rest = _subcommands(parser)[rest[0]], f"{name} {rest[0]}", rest[1:]
    return parser, rest, name


def _options(parser: argparse.ArgumentParser) -> set[str]:
    return {s for a in parser._actions for s in a.option_strings if s not in ("-h", "--help")}


def _named(rest: list[str]) -> list[str]:
    named = []
    for token in rest:
        token = token.strip("[]").split("=")[0]
        if re.fullmatch(r"--?[A-Za-z][\w-]*", token):
            named.append(token)
    return named


def problems(cmd: Command) -> list[str]:
    """What is wrong with one command line, as ``where: …`` strings."""
    tokens = _tokens(cmd)
    parser, rest, name = _subparser(tokens)
    known = _options(parser)
    out = [f"{cmd.where}: `{cmd.text}`: {name} has no option {opt}"
           for opt in _named(rest) if opt not in known]
    if cmd.kind == "synopsis":
        listed = set(_named(rest))
        missing = sorted(known - listed)
        if missing:
            out.append(f"{cmd.where}: the synopsis of {name} leaves out {', '.join(missing)}")
    elif cmd.kind == "block" and not out and not any(PLACEHOLDER.search(t) for t in tokens):
        err = io.StringIO()
        try:
            with contextlib.redirect_stderr(err):
                PARSER.parse_args(tokens)
        except SystemExit:
            message = err.getvalue().strip().splitlines()
            out.append(f"{cmd.where}: `{cmd.text}` does not parse: "
                       f"{message[-1] if message else 'exit'}")
    return out


ALL = [c for p in DOCS for c in commands(p)]


def test_the_docs_have_commands_of_every_kind():
    kinds = {c.kind for c in ALL}
    assert kinds == {"block", "synopsis", "inline"}
    assert sum(c.kind == "synopsis" for c in ALL) >= 5


@pytest.mark.parametrize("path", DOCS, ids=lambda p: p.name)
def test_every_command_line_agrees_with_the_parser(path: Path):
    found = [p for c in commands(path) for p in problems(c)]
    assert not found, "\n".join(found)


BROKEN = """# doc

See `run --from-run` and `senmp plot --formats png`.

<!-- no-run -->
```bash
senmp run examples/thesis/xor.xml --from-run runs/a
senmp run examples/thesis/xor.xml --seed one
senmp run FILE --seed S      # placeholders: only the option names are checked
senmp run examples/thesis/xor.xml --seed 1 --out runs/b   # fine
```

```text
senmp resume DIR [--workers K]
senmp plot RUN_DIR... [--generations LIST] [--out DIR] [--format png,svg]
```
"""


def test_a_wrong_command_is_caught(tmp_path: Path):
    found = sorted(p.removeprefix(str(tmp_path) + "/")
                   for c in commands(tmp_path / "doc.md", BROKEN) for p in problems(c))
    assert found == [
        "doc.md:14: the synopsis of senmp resume leaves out --backend, --log, --quiet",
        "doc.md:3: `senmp plot --formats png`: senmp plot has no option --formats",
        "doc.md:3: `senmp run --from-run`: senmp run has no option --from-run",
        "doc.md:7: `senmp run examples/thesis/xor.xml --from-run runs/a`: senmp run has no "
        "option --from-run",
        "doc.md:8: `senmp run examples/thesis/xor.xml --seed one` does not parse: senmp run: "
        "error: argument --seed: 'one' is not an integer (allowed: an integer >= 0)",
    ]
