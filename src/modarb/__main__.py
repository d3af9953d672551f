"""``python -m modarb``: the same as the ``modarb`` command."""

from modarb.cli import main

if __name__ == "__main__":
    main()
