"""`ciliahop frequency`, `friction`, `compare`, `fit`: the paper's experiments (Figs. 4b, 7, 8, 9) on measured data."""

from __future__ import annotations

import click

COMMANDS: list[click.Command] = []
