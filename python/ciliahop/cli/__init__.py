"""The `ciliahop` command line: `simulate`, `params`, `bench`, `terrain`, `gait`, and the
commands of the experiments, design and visual modules.

Each command lives in its own module; `_common` holds the shared --preset/--config/--set
options and the one-line error report.
"""

from __future__ import annotations

import click

from .._core import __version__
from . import design, experiments, visual
from ._common import name_every_path
from .bench import bench
from .gait import gait
from .params import params
from .simulate import simulate
from .terrain import terrain

__all__ = ["main"]


@click.group(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(__version__, "--version", prog_name="ciliahop")
def main() -> None:
    """Simulate ciliary micro-hopping robots (Nagaoka & Yoshida, IROS 2013).

    Parameters are SI (angles in degrees only where a key ends in _deg): start from a preset,
    replace keys with a TOML file (--config) and single values with --set KEY=VALUE.
    `ciliahop params` lists every key with its unit.
    """


main.add_command(simulate)
main.add_command(params)
main.add_command(bench)
main.add_command(terrain)
main.add_command(gait)
for _command in experiments.COMMANDS + design.COMMANDS + visual.COMMANDS:
    main.add_command(_command)
name_every_path(main)
