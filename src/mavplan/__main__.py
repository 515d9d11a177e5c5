import sys

from mavplan.cli.main import main

sys.exit(main())
