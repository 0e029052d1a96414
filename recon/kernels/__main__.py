"""`python -m recon.kernels`: build every compiled kernel into the cache (the set-up runs it)."""

from recon.kernels import main

raise SystemExit(main())
