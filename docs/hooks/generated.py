"""mkdocs hook: pages generated from the code at build time (one source for each fact).

``<!-- parameter-keys -->`` in a page becomes the table of every parameter-set key, built from the record
definitions and the shipped file by :func:`dp_hev.model.parameter_reference.parameter_keys` (the same table
``dp-hev vehicle keys`` prints); ``<!-- cli-reference -->`` becomes every command's ``--help``."""


def on_page_markdown(markdown, page, config, files):
    if "<!-- parameter-keys -->" in markdown:
        from dp_hev.model.parameter_reference import format_parameter_keys, parameter_keys
        markdown = markdown.replace("<!-- parameter-keys -->", format_parameter_keys(parameter_keys()))
    return _expand_cli(markdown)


def _cli_reference() -> str:
    """Every command's ``--help``, from the parser the command line itself uses (one source for each option's
    help: the page cannot drift from ``dp-hev COMMAND --help``)."""
    import argparse
    import os

    from dp_hev.cli.app import build_parser
    os.environ["COLUMNS"] = "110"                       # argparse wraps at the terminal's width
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    out = ["```text", parser.format_help().rstrip(), "```", ""]

    def walk(name, p):
        out.extend([f"## `dp-hev {name}`", "", "```text", p.format_help().rstrip(), "```", ""])
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                for child, cp in a.choices.items():
                    walk(f"{name} {child}", cp)

    for name, p in sub.choices.items():
        walk(name, p)
    return "\n".join(out)


def _expand_cli(markdown):
    if "<!-- cli-reference -->" in markdown:
        markdown = markdown.replace("<!-- cli-reference -->", _cli_reference())
    return markdown
