"""``python -m dlcc``: the ``dlcc`` command.

Python imports the ``dlcc`` package (CasADi, NumPy, SciPy) before this module runs,
so Ctrl-C during those first moments is Python's own (a traceback); the installed
``dlcc`` command and ``python -m dlcc_entry`` answer it from the start
(:mod:`dlcc_entry`).
"""

from dlcc_entry import main

raise SystemExit(main())
