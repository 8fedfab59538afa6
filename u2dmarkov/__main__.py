"""``python -m u2dmarkov``: the same as the ``u2dmarkov`` command."""
import sys

from .cli.main import main

if __name__ == "__main__":
    sys.exit(main())
