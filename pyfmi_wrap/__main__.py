import sys

from pyfmi_wrap.cli import main

sys.exit(main())
