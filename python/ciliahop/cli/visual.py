"""`ciliahop animate`, `report`: the robot drawn hopping, and a one-page HTML report of a run."""

from __future__ import annotations

import click

COMMANDS: list[click.Command] = []
