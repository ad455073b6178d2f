import sys

from ltlkit.cli import main

sys.exit(main())
