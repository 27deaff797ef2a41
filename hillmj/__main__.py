import sys

try:
    from .cli import main
except KeyboardInterrupt:  # Ctrl-C while hillmj itself is still importing: the CLI's line, no traceback
    print("hillmj: interrupted", file=sys.stderr)
    sys.exit(130)

sys.exit(main())
