"""Regenerate the option tables of docs/cli.md from the argparse definitions.

    PYTHONPATH=<folder holding gyroval> python docs/make_cli_reference.py          # rewrite docs/cli.md
    PYTHONPATH=<folder holding gyroval> python docs/make_cli_reference.py --check  # exit 1 if it differs

docs/cli.md is hand-written prose (what each command does, its outputs and JSON keys, exit codes)
around generated blocks, one per command plus one per option group that several commands share:

    <!-- BEGIN generated: gyroval report -->
    ...
    <!-- END generated -->

Only the text between the markers is rewritten; a command that argparse has and docs/cli.md lacks
gets a new section at the end, a block for a command argparse lacks is an error. The one input is
the public parser builder ``gyroval.validation.cli.build_parser()`` (tests/test_cli_reference.py
fails when the file and the parser differ).
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

CLI_MD = Path(__file__).resolve().parent / "cli.md"
BLOCK = re.compile(r"<!-- BEGIN generated: (?P<name>[^>]+?) -->\n.*?<!-- END generated -->", re.S)
_DEFAULT_GROUPS = {"options", "optional arguments", "positional arguments"}


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, tuple[argparse.ArgumentParser, str]]:
    """{name: (subparser, one-line help)} in the order argparse lists them."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help or "" for a in action._choices_actions}
            return {name: (sub, helps.get(name, sub.description or "")) for name, sub in action.choices.items()}
    return {}


def _options(group) -> list[argparse.Action]:
    return [a for a in group._group_actions
            if a.option_strings and a.help is not argparse.SUPPRESS and not isinstance(a, argparse._HelpAction)]


def _cell(text: str) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


def _help(action: argparse.Action, prog: str) -> str:
    """The help text as ``--help`` prints it (%(default)s expanded, %% -> %)."""
    params = {k: v for k, v in vars(action).items() if v is not argparse.SUPPRESS}
    params["prog"] = prog
    if params.get("choices") is not None:
        params["choices"] = ", ".join(map(str, params["choices"]))
    return (action.help or "") % params


def _value(action: argparse.Action) -> str:
    if action.nargs == 0:
        return "flag"
    if action.choices is not None:
        kind = " \\| ".join(f"`{c}`" for c in action.choices)
    else:
        kind = getattr(action.type, "__name__", "str") if action.type is not None else "str"
    if action.nargs in ("+", "*"):
        kind += " (one or more)" if action.nargs == "+" else " (any number)"
    elif isinstance(action.nargs, int) and action.nargs > 1:
        kind += f" ({action.nargs} values)"
    if isinstance(action, argparse._AppendAction):
        kind += " (repeatable)"
    return kind


def _default(action: argparse.Action) -> str:
    if action.required:
        return "required"
    d = action.default
    if d is None or d is argparse.SUPPRESS or (action.nargs == 0 and d is False):
        return "—"
    if isinstance(d, bool):
        return "on" if d else "off"
    if isinstance(d, (list, tuple)):
        return "`" + " ".join(map(str, d)) + "`"
    return f"`{d}`"


def _name(action: argparse.Action) -> str:
    if action.nargs == 0:
        return " / ".join(f"`{s}`" for s in action.option_strings)
    metavar = action.metavar or action.dest.upper()  # choices: listed in the value column
    if action.nargs == "+":
        metavar = f"{metavar} [{metavar} ...]"
    return " / ".join(f"`{s} {metavar}`" for s in action.option_strings)


def _row(action: argparse.Action, prog: str) -> str:
    return f"| {_name(action)} | {_value(action)} | {_default(action)} | {_cell(_help(action, prog))} |"


def _table(actions: list[argparse.Action], prog: str) -> list[str]:
    return ["| option | value | default | meaning |", "|---|---|---|---|", *(_row(a, prog) for a in actions)]


def _groups(sub: argparse.ArgumentParser) -> list[tuple[str | None, list[argparse.Action]]]:
    """(title, options) per argument group; title None for the parser's own options."""
    out = []
    for group in sub._action_groups:
        opts = _options(group)
        if opts:
            out.append((None if group.title in _DEFAULT_GROUPS else group.title, opts))
    return out


def _shared_groups(commands) -> dict[str, dict[str, str]]:
    """Groups with the same title in several commands whose common options read the same: {title: {option: row}}."""
    seen: dict[str, dict[str, str]] = {}
    count: dict[str, int] = {}
    clash: set[str] = set()
    for name, (sub, _) in commands.items():
        for title, opts in _groups(sub):
            if title is None:
                continue
            count[title] = count.get(title, 0) + 1
            rows = seen.setdefault(title, {})
            for a in opts:
                row = _row(a, f"gyroval {name}")
                if rows.setdefault(a.option_strings[0], row) != row:
                    clash.add(title)
    return {t: rows for t, rows in seen.items() if count[t] > 1 and t not in clash}


def blocks(parser: argparse.ArgumentParser | None = None) -> dict[str, str]:
    """{block name: generated Markdown} for every shared group, the top level and every command."""
    if parser is None:
        from gyroval.validation.cli import build_parser
        parser = build_parser()
    commands = _subcommands(parser)
    shared = _shared_groups(commands)
    out: dict[str, str] = {}
    for title, rows in shared.items():
        out[f"group {title}"] = "\n".join(["| option | value | default | meaning |", "|---|---|---|---|",
                                           *rows.values()])
    top = [a for g in parser._action_groups for a in _options(g)]
    lines = ["`gyroval COMMAND [options]`; commands: " + ", ".join(f"`{c}`" for c in commands) + "."]
    if top:
        lines += ["", *_table(top, parser.prog)]
    out[parser.prog] = "\n".join(lines)
    for name, (sub, help_text) in commands.items():
        prog = f"{parser.prog} {name}"
        lines = [f"`{prog}`: {_cell(help_text)}."]
        for title, opts in _groups(sub):
            if title in shared:
                lines += ["", f"Options of the group *{title}* (table above): "
                          + ", ".join(f"`{a.option_strings[0]}`" for a in opts) + "."]
            elif title is None:
                lines += ["", *_table(opts, prog)]
            else:
                lines += ["", f"*{_cell(title)}*:", "", *_table(opts, prog)]
        out[prog] = "\n".join(lines)
    return out


def _wrap(name: str, body: str) -> str:
    return f"<!-- BEGIN generated: {name} -->\n{body}\n<!-- END generated -->"


def render(text: str, generated: dict[str, str]) -> str:
    """``text`` with every generated block rewritten; missing commands appended; unknown blocks an error."""
    unknown = [m["name"] for m in BLOCK.finditer(text) if m["name"] not in generated]
    if unknown:
        raise ValueError(f"docs/cli.md documents {', '.join(unknown)}, which the argparse definitions lack")
    text = BLOCK.sub(lambda m: _wrap(m["name"], generated[m["name"]]), text)
    present = {m["name"] for m in BLOCK.finditer(text)}
    for name, body in generated.items():
        if name not in present:
            text = text.rstrip("\n") + f"\n\n## {name}\n\n{_wrap(name, body)}\n"
    return text


def main(argv: list[str] | None = None) -> int:
    check = "--check" in (argv if argv is not None else sys.argv[1:])
    old = CLI_MD.read_text() if CLI_MD.exists() else "# The gyroval command line\n"
    new = render(old, blocks())
    if check:
        if new != old:
            print(f"{CLI_MD} differs from the argparse definitions: run python docs/make_cli_reference.py",
                  file=sys.stderr)
            return 1
        return 0
    CLI_MD.write_text(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
