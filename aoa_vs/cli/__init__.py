"""The ``aoa-vs`` command line: a thin layer over the Python API.

Each stage's command lives in its own module here and only parses options, calls the API and
prints. Errors derived from :class:`aoa_vs.errors.AoaVsError` become one line on stderr and a
non-zero exit; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import importlib
import sys

import click

from .. import __version__
from ..errors import AoaVsError

#: (module, command attribute) for each stage; modules are imported lazily so that
#: ``aoa-vs --help`` stays fast and one stage's heavy imports do not slow another.
COMMANDS: dict[str, str] = {
    "generate": "aoa_vs.cli.generate:generate",
    "fit": "aoa_vs.cli.fit:fit",
    "validate": "aoa_vs.cli.validate:validate",
    "import": "aoa_vs.cli.import_:import_logs",
    "monitor": "aoa_vs.cli.monitor:monitor",
    "export": "aoa_vs.cli.export:export",
    "stream": "aoa_vs.cli.stream:stream",
}


class _LazyGroup(click.Group):
    def list_commands(self, ctx: click.Context) -> list[str]:
        return [name for name in COMMANDS if self._load(name) is not None]

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        return self._load(name)

    @staticmethod
    def _load(name: str) -> click.Command | None:
        target = COMMANDS.get(name)
        if target is None:
            return None
        module_name, attr = target.split(":")
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name == module_name:  # stage not built yet
                return None
            raise
        return getattr(module, attr)


@click.group(cls=_LazyGroup)
@click.version_option(__version__, prog_name="aoa-vs")
def cli() -> None:
    """Angle-of-attack virtual sensor: generate flights, fit FP-NARX models, validate them."""


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point."""
    try:
        cli.main(args=argv, prog_name="aoa-vs", standalone_mode=False)
    except AoaVsError as exc:
        click.echo(f"aoa-vs: error: {exc}", err=True)
        sys.exit(exc.exit_code)
    except click.exceptions.Abort:
        click.echo("aoa-vs: aborted", err=True)
        sys.exit(130)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)


if __name__ == "__main__":  # pragma: no cover
    main()
