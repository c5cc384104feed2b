"""``.. symcal-cli::``: the command-line reference, generated from ``build_parser()`` itself.

Every subcommand (recursively, ``urdf import`` included) becomes a section with its
description, its usage, a table of its options (the help text as ``--help`` expands it,
defaults filled in) and its example. The help strings are shown as plain text, never parsed
as markup, so a glob ``*`` or a ``|`` in a help text cannot break the build.
"""

from __future__ import annotations

import argparse

from docutils import nodes
from sphinx.util.docutils import SphinxDirective


def subcommands(parser, prefix="symcal"):
    """``(full name, parser)`` of `parser` and every subcommand below it, in help order."""
    out = [(prefix, parser)]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out += subcommands(sub, f"{prefix} {name}")
    return out


def option_rows(parser):
    """``(names, help)`` of every option and positional of `parser` (``-h`` included)."""
    fmt = parser._get_formatter()
    rows = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            # one word in the first column; the commands, each with its section, in the second
            rows.append(("COMMAND", "one of: " + ", ".join(action.choices)))
            continue
        elif action.option_strings:
            names = ", ".join(action.option_strings)
            if action.nargs != 0:
                names += " " + fmt._format_args(action, fmt._get_default_metavar_for_optional(action))
        else:
            names = fmt._format_args(action, fmt._get_default_metavar_for_positional(action))
        text = fmt._expand_help(action) if action.help and action.help != argparse.SUPPRESS else ""
        if isinstance(action, argparse._VersionAction) and not text:
            text = "show the version and exit"
        rows.append((names, " ".join(text.split())))
    return rows


def _table(rows):
    table = nodes.table(classes=["symcal-cli-options"])
    group = nodes.tgroup(cols=2)
    table += group
    group += nodes.colspec(colwidth=30)
    group += nodes.colspec(colwidth=70)
    body = nodes.tbody()
    for names, text in rows:
        row = nodes.row()
        row += nodes.entry("", nodes.paragraph("", "", nodes.literal(names, names)))
        row += nodes.entry("", nodes.paragraph(text, text))
        body += row
    group += body
    return table


class SymcalCli(SphinxDirective):
    """Render every command of ``symcal.cli.main.build_parser()``."""

    def run(self):
        from symcal.cli.main import build_parser

        out = []
        for full, parser in subcommands(build_parser()):
            section = nodes.section(ids=[nodes.make_id(full)], names=[nodes.fully_normalize_name(full)])
            section += nodes.title(full, full)
            if parser.description:
                text = parser.description.replace("``", "")  # a docstring's inline literals
                section += nodes.paragraph(text, text)
            usage = parser.format_usage().removeprefix("usage: ").strip()
            section += nodes.literal_block(usage, usage, language="text")
            section += _table(option_rows(parser))
            if parser.epilog:
                section += nodes.literal_block(parser.epilog, parser.epilog, language="text")
            self.state.document.note_implicit_target(section)
            out.append(section)
        return out


def setup(app):
    app.add_directive("symcal-cli", SymcalCli)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
