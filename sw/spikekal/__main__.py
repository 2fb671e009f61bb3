"""Allows ``python -m spikekal``."""
from spikekal.cli import main

raise SystemExit(main())
