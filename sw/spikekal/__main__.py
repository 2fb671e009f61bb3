"""Allows ``python -m spikekal``."""
from spikekal.commands.cli import main

raise SystemExit(main())
