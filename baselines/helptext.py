"""Command help as plain text: the module docstrings the commands print are reStructuredText for the API
pages; ``--help`` shows them without the markup (double backticks, ``:func:`` roles) and keeps their line
breaks and bullets."""

from __future__ import annotations

import argparse
import re

_ROLE = re.compile(r":(?:func|class|mod|data|meth|attr|obj|exc):`~?([^`]+)`")


def plain_help(doc: str | None) -> str:
    """``doc`` without reST markup: ``x`` and `x` become x, a role :func:`~a.b` its target's last name."""
    text = _ROLE.sub(lambda m: m.group(1).rsplit(".", 1)[-1] if m.group(0).count("~") else m.group(1), doc or "")
    return text.replace("``", "").replace("`", "")


def command_parser(prog: str, doc: str | None, **kw: object) -> argparse.ArgumentParser:
    """The parser of ``python -m <prog>``: its name in the usage line, its docstring as plain text."""
    return argparse.ArgumentParser(
        prog=prog, description=plain_help(doc), formatter_class=argparse.RawDescriptionHelpFormatter, **kw
    )
