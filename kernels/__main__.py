"""`python -m kernels`: build every compiled kernel into the cache (the set-up runs it)."""

from kernels import main

raise SystemExit(main())
