"""mkdocs hook: pages generated from the code at build time (one source for each fact).

``<!-- parameter-keys -->`` in a page becomes the table of every parameter-set key, built from the record
definitions and the shipped file by :func:`dp_hev.model.parameter_reference.parameter_keys` (the same table
``dp-hev vehicle keys`` prints); ``<!-- cli-reference -->`` becomes every command's ``--help``, from the parser
the command line itself uses, so the page cannot drift from ``dp-hev COMMAND --help``."""

import argparse
import os


def _help_pages(parser: argparse.ArgumentParser) -> list[str]:
    """``dp-hev --help`` as a fenced block, then each command's under its own heading (the commands take their
    actions, e.g. ``suite list``, as a positional choice: one parser each)."""
    out = ["```text", parser.format_help().rstrip(), "```", ""]
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, p in sub.choices.items():
        out += [f"## `dp-hev {name}`", "", "```text", p.format_help().rstrip(), "```", ""]
    return out


def on_page_markdown(markdown, page, config, files):
    if "<!-- parameter-keys -->" in markdown:
        from dp_hev.model.parameter_reference import format_parameter_keys, parameter_keys
        markdown = markdown.replace("<!-- parameter-keys -->", format_parameter_keys(parameter_keys()))
    if "<!-- cli-reference -->" in markdown:
        from dp_hev.cli.app import build_parser
        before = os.environ.get("COLUMNS")
        os.environ["COLUMNS"] = "110"              # argparse wraps at the terminal's width: a fixed one for the page
        try:
            text = "\n".join(_help_pages(build_parser()))
        finally:
            if before is None:
                del os.environ["COLUMNS"]
            else:
                os.environ["COLUMNS"] = before
        markdown = markdown.replace("<!-- cli-reference -->", text)
    return markdown
