"""Command-line interface: ``python -m octoprint_impression <command> …``.

Every command shares the same rules: settings come from ``--settings FILE``
(JSON or YAML, the nested tree of :mod:`octoprint_impression.core.config`)
and ``--set key=value``; bad input ends with exit code 2 and one line
``error: …`` on stderr, no traceback and no output file (outputs are written
atomically).  Commands register themselves in :data:`COMMANDS`.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable, Sequence
from typing import Any

from ..core.config import Settings, apply_overrides, settings_from_dict
from ..core.errors import ImpressionError

__all__ = [
    "COMMANDS",
    "UsageError",
    "check_distinct_files",
    "check_input_file",
    "check_output_file",
    "count",
    "load_settings",
    "main",
    "progress_printer",
]

EXIT_USAGE = 2


class UsageError(Exception):
    """Bad command-line input that is not an ImpressionError (a missing file, …)."""


#: name -> (add_arguments(parser), run(args) -> int, help)
COMMANDS: dict[
    str, tuple[Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], int], str]
] = {}


def command(name: str, help: str) -> Callable[[Any], Any]:
    """Register a sub-command module's ``add_arguments`` and ``run``."""

    def register(module: Any) -> Any:
        COMMANDS[name] = (module.add_arguments, module.run, help)
        return module

    return register


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, as for bad input
        self.print_usage(sys.stderr)
        sys.stderr.write(f"error: {message}\n")
        raise SystemExit(EXIT_USAGE)


def add_settings_arguments(parser: argparse.ArgumentParser) -> None:
    """``--settings FILE`` and repeated ``--set key=value``."""
    parser.add_argument(
        "--settings",
        metavar="FILE",
        help="settings file (JSON or YAML) with the nested settings tree; see docs/settings.md",
    )
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one setting, e.g. --set image.k=8 --set toolpath.strategy=walk",
    )


def load_settings(path: str | None, overrides: Sequence[str] = (), **extra: Any) -> Settings:
    """Read, merge and validate settings for a command.

    ``extra`` holds dotted keys from dedicated options (``placement.width_mm``).
    """
    data: dict[str, Any] = {}
    if path:
        try:
            # utf-8-sig: an editor's byte-order mark is no part of the settings
            with open(path, encoding="utf-8-sig") as fh:
                text = fh.read()
        except OSError as exc:
            raise UsageError(f"cannot read settings file {path}: {exc.strerror}") from None
        except UnicodeDecodeError:
            raise UsageError(f"settings file {path} is not UTF-8 text (save it as UTF-8)") from None
        try:
            if path.lower().endswith((".yaml", ".yml")):
                import yaml

                data = yaml.safe_load(text) or {}
            else:
                data = json.loads(text)
        except Exception as exc:  # any parse error is the user's file, not our bug
            # One line: a YAML error spans several, with carets under the text.
            mark, problem = getattr(exc, "problem_mark", None), getattr(exc, "problem", None)
            reason = (
                f"line {mark.line + 1}, column {mark.column + 1}: {problem}"
                if mark is not None and problem
                else " ".join(str(exc).split())
            )
            raise UsageError(f"settings file {path} is not valid JSON/YAML: {reason}") from None
        if not isinstance(data, dict):
            raise UsageError(f"settings file {path} must hold a mapping")
    data = apply_overrides(data, list(overrides))
    data = apply_overrides(data, {k: v for k, v in extra.items() if v is not None})
    return settings_from_dict(data)


def count(n: int, singular: str, plural: str | None = None) -> str:
    """``n`` with its noun in the right number: ``count(1, "mix", "mixes")`` is ``"1 mix"``."""
    return f"{n} {singular if n == 1 else (plural or singular + 's')}"


def check_input_file(path: str) -> None:
    """Refuse a missing or unreadable input early, with a clear message."""
    if os.path.isdir(path):
        raise UsageError(f"{path} is a directory, not a file")
    if not os.path.isfile(path):
        raise UsageError(f"no such file: {path}")
    if not os.access(path, os.R_OK):
        raise UsageError(f"cannot read {path}")


def check_output_file(path: str | None, what: str | None = None) -> None:
    """Refuse an output that cannot be written before any work is done.

    ``what`` names the output in the message ("G-code", "preview").
    """
    if path is None:
        return
    label = f"{what} {path}" if what else path
    if not path.strip() or path.endswith(("/", os.sep)):
        raise UsageError(f"cannot write {label.strip() or 'output'}: give a file name")
    directory = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(directory):
        raise UsageError(f"cannot write {label}: no such directory")
    if not os.access(directory, os.W_OK):
        raise UsageError(f"cannot write {label}: the directory is not writable")
    if os.path.isdir(path):
        raise UsageError(f"cannot write {label}: it is a directory")


#: The files a command reads (argparse dests, with what the message calls them) and
#: those it writes; every command's arguments use these names.
INPUT_FILES = {
    "image": "input image",
    "photo": "photo",
    "gcode": "G-code",
    "recipes": "recipes",
    "spools": "spool list",
    "settings": "settings file",
}
OUTPUT_FILES = ("output", "preview", "stats", "json", "render", "render_first", "heatmap", "key",
                "settings_out")  # fmt: skip


def _same_file(a: str, b: str) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist (yet)
        return os.path.realpath(a) == os.path.realpath(b)


def check_distinct_files(args: argparse.Namespace) -> None:
    """Refuse an output that would overwrite an input or another output, before any work.

    ``--settings-out`` may name the ``--settings`` file: it updates the settings in place
    (written atomically once they are read).  No command reads standard input or writes
    standard output for a file argument, so ``-`` is a file like any other.
    """

    def named(dest: str) -> str | None:
        value = getattr(args, dest, None)
        return value if isinstance(value, str) and value else None

    outputs = [(dest, named(dest)) for dest in OUTPUT_FILES if named(dest)]
    for k, (dest, path) in enumerate(outputs):
        if any(_same_file(path, other) for _, other in outputs[:k]):  # type: ignore[arg-type]
            raise UsageError(f"every output must be a different file: {path} is named twice")
        for source, label in INPUT_FILES.items():
            given = named(source)
            if given and not (dest, source) == ("settings_out", "settings"):
                if _same_file(path, given):  # type: ignore[arg-type]
                    raise UsageError(f"an output file must not overwrite the {label} {given}")


def progress_printer(label: str) -> Callable[[float], None] | None:
    """A one-line progress bar on stderr when it is a terminal, else None."""
    if not sys.stderr.isatty():
        return None
    last = [-1]

    def show(fraction: float) -> None:
        pct = int(fraction * 100)
        if pct == last[0]:
            return
        last[0] = pct
        bar = "#" * (pct // 4)
        sys.stderr.write(f"\r{label} [{bar:<25}] {pct:3d}%")
        if pct >= 100:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The command line's parser.

    With ``argv`` naming a sub-command first, only that one is loaded: some load the
    numeric stack when imported, which takes seconds, and the command named should
    not wait for the others.  Otherwise (``--help``, no or an unknown command) all are.
    """
    from . import commands

    named = argv[0] if argv else None
    commands.load([named] if named in commands.NAMES else commands.NAMES)
    parser = _Parser(
        prog="python -m octoprint_impression",
        description="Turn an image into G-code for a mixing (diamond) hotend.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name, (add_arguments, _run, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        add_arguments(p)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the process exit code."""
    if argv is None:
        argv = sys.argv[1:]
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    _add, run, _help = COMMANDS[args.command]
    try:
        check_distinct_files(args)
        return run(args)
    except (ImpressionError, UsageError) as exc:
        sys.stderr.write(f"error: {exc}\n")
        return EXIT_USAGE
    except KeyboardInterrupt:
        sys.stderr.write("error: interrupted\n")
        return 130
    except MemoryError:
        sys.stderr.write("error: out of memory; try a smaller painting or image\n")
        return EXIT_USAGE
