"""``python -m femurbook``: the same commands as the ``femurbook`` script."""
import sys

from .cli import main

sys.exit(main())
