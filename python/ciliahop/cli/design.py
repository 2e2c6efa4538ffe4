"""`ciliahop sweep`, `optimize`, `sensitivity`, `plot-sweep`: design exploration in-process or on Dask."""

from __future__ import annotations

import click

COMMANDS: list[click.Command] = []
