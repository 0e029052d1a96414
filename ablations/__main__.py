"""`python -m ablations ...` is `ablate ...`."""

from __future__ import annotations

from ablations.cli import main

raise SystemExit(main())
