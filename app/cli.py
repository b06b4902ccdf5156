"""The `nicol-app` command line: one sub-command group per room, user mistakes shown as one clear line."""

from __future__ import annotations

import sys

import typer
from rich.console import Console
from rich.markup import escape

from nicol.app.commands import register_commands
from nicol.app.entry import first_ctrl_c_stops
from nicol.app.run_status import EXIT_CTRL_C
from nicol.config.errors import CTRL_C_REASON, NicolError
from nicol.face import FaceError

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_INVALID = 2

app = typer.Typer(
    name="nicol-app",
    help="Write collaborative scenarios for NICOL and run them on the simulator or the real robot.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
register_commands(app)

_stderr = Console(stderr=True, highlight=False, emoji=False)


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; a user's mistake (bad file, bad value, missing device) ends with exit 2 and one line, Ctrl-C
    with exit 130 and one line (a second Ctrl-C cannot cut the clean-up of the first: `entry`)."""
    with first_ctrl_c_stops():
        return _main(argv)


def _main(argv: list[str] | None) -> int:
    try:
        code = app(args=argv, standalone_mode=False)
    except (NicolError, FaceError) as error:
        _stderr.print(f"[bold red]error:[/] {escape(str(error))}", markup=True, soft_wrap=True)
        return EXIT_INVALID
    except typer.Exit as done:
        code = done.exit_code
    except typer.Abort:
        _stderr.print("aborted")
        return EXIT_FAILED
    except KeyboardInterrupt:  # landing outside a command (typer answers one inside with exit 130)
        code = EXIT_CTRL_C
    except typer.TyperException as error:  # usage errors (unknown option, bad value) in non-standalone mode
        show = getattr(error, "show", None)
        if callable(show):
            show()
        else:
            _stderr.print(f"error: {escape(str(error))}")
        return EXIT_INVALID
    code = code if isinstance(code, int) else EXIT_OK
    if code == EXIT_CTRL_C:  # also typer's answer to a Ctrl-C a command let through, which it returns silently
        _stderr.print(CTRL_C_REASON, markup=False)
    return code


if __name__ == "__main__":  # `python -m nicol.app.cli`; `nicol-app` is `entry.main`, which takes Ctrl-C over earlier
    sys.exit(main())
