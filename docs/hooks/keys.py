"""mkdocs hook: pages generated from the code at build time (one source for each fact).

``<!-- parameter-keys -->`` in a page becomes the table of every parameter-set key, built from the record
definitions and the shipped file by :func:`dp_hev.model.parameter_reference.parameter_keys` (the same table
``dp-hev vehicle keys`` prints)."""


def on_page_markdown(markdown, page, config, files):
    if "<!-- parameter-keys -->" in markdown:
        from dp_hev.model.parameter_reference import format_parameter_keys, parameter_keys
        markdown = markdown.replace("<!-- parameter-keys -->", format_parameter_keys(parameter_keys()))
    return markdown
