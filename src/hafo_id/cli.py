"""The hafo-id command line: check, ingest, simulate and record lift-test data.

Each sub-command lives in the layer it belongs to and exposes two functions,
``add_arguments(parser)`` and ``run(args) -> int`` (or, for a module holding several
sub-commands, ``add_<name>_arguments`` and ``run_<name>``: ``module:name`` below).
Only the module of the sub-command that is asked for is imported, so ``hafo-id
validate`` does not pay for numba or matplotlib.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

#: sub-command -> (module[:name], one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "validate": ("hafo_id.io.cli", "check raw datasets against the raw-data contract"),
    "ingest": ("hafo_id.io.cli_ingest", "convert one raw dataset to SI parquet files"),
    "new-dataset": ("hafo_id.io.cli_new", "write a commented dataset.yaml template and a header-only CSV"),
    "simulate": ("hafo_id.circuit.cli", "simulate one lift test and write the time series as CSV"),
    "params": ("hafo_id.parameters.cli:params",
               "list the model's parameters: names, units, prototype values and ranges"),
    "effects": ("hafo_id.parameters.cli:effects",
                "list the effect library: parameters, units, defaults and bounds"),
    "bench": ("hafo_id.bench.cli", "record datasets on the virtual test bench"),
}


def _has_default(action: argparse.Action) -> bool:
    d = action.default
    return not (d is None or d is argparse.SUPPRESS or isinstance(d, bool) or d == [])


class HelpFormatter(argparse.HelpFormatter):
    """Every option's default in ``--help``, unless its help text already says it
    (or there is none to say: a switch, a repeatable option, no value)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if (_has_default(action) and "default" not in text.lower()
                and action.option_strings):
            text = f"{text} (default: %(default)s)".strip()
        return text


def _show_defaults(parser: argparse.ArgumentParser) -> None:
    """Give every option of ``parser`` and its sub-parsers a help line that shows its
    default, and the formatter that prints it."""
    parser.formatter_class = HelpFormatter
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                _show_defaults(sub)
        elif action.help is None and _has_default(action):
            action.help = "(default: %(default)s)"


def _parser() -> argparse.ArgumentParser:
    from hafo_id import __version__

    parser = argparse.ArgumentParser(
        prog="hafo-id", formatter_class=HelpFormatter,
        description="hafo-id: parameter identification and model validation of the HAFO "
                    "hydraulic power transmission. 'hafo-id COMMAND --help' describes a command.")
    parser.add_argument("--version", action="version", version=f"hafo-id {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (_module, help_text) in COMMANDS.items():
        sub.add_parser(name, help=help_text, add_help=False)
    return parser


def _command(name: str):
    """(add_arguments, run) of a sub-command."""
    module_name, _, fn = COMMANDS[name][0].partition(":")
    module = importlib.import_module(module_name)
    if fn:
        return getattr(module, f"add_{fn}_arguments"), getattr(module, f"run_{fn}")
    return module.add_arguments, module.run


def _quiet_stdout() -> None:
    """After a closed pipe (``hafo-id simulate | head``): send what is left to
    /dev/null, so that Python's final flush does not fail again."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in COMMANDS:
        parser = _parser()
        parser.parse_args(argv)  # handles --help, --version and unknown commands
        parser.print_help()
        return 2
    name = argv[0]
    add_arguments, run = _command(name)
    sub = argparse.ArgumentParser(prog=f"hafo-id {name}", description=COMMANDS[name][1],
                                  formatter_class=HelpFormatter)
    add_arguments(sub)
    _show_defaults(sub)
    args = sub.parse_args(argv[1:])
    try:
        return int(run(args) or 0)
    except BrokenPipeError:  # the reader stopped reading (| head): not an error
        _quiet_stdout()
        return 0
    except OSError as exc:  # a file that cannot be read or written: one line, no traceback
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"hafo-id {name}: {where}{exc.strerror or exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
