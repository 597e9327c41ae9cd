"""``python -m jaxtraj``: the command line."""

from .cli import run

run()
