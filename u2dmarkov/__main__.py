"""``python -m u2dmarkov``: the same as the ``u2dmarkov`` command."""
import sys

from .util.signals import exit_while_starting

exit_while_starting(130, "u2dmarkov: interrupted")     # before the commands' imports
from .cli.main import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
