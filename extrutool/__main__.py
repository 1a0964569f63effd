import sys

from extrutool.commands.main import main

sys.exit(main())
