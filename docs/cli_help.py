"""A Sphinx directive ``cli-help``: the help of ``exuwalker`` and of every command, as the
command line prints it (the reference can never differ from the code)."""
from docutils import nodes
from docutils.parsers.rst import Directive


class CliHelp(Directive):
    """``exuwalker --help``, then one section per command with ``exuwalker CMD --help``."""

    def run(self):
        from exuwalker.cli import build_parser
        ap = build_parser()
        out = [nodes.literal_block(text=ap.format_help().rstrip())]
        sub = next(a for a in ap._actions if a.__class__.__name__ == "_SubParsersAction")
        for name, parser in sub.choices.items():
            sec = nodes.section(ids=[nodes.make_id(f"exuwalker-{name}")])
            sec += nodes.title(text=f"exuwalker {name}")
            sec += nodes.literal_block(text=parser.format_help().rstrip())
            out.append(sec)
        return out


def setup(app):
    app.add_directive("cli-help", CliHelp)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
