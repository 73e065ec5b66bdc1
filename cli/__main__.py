import sys

from lazyrig.cli.main import main

sys.exit(main())
