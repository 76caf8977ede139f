import sys
from pathlib import Path

# The project root on sys.path, so tests import generators/, tests/, pyfmi_wrap/, hdl_sim/.
sys.path.insert(0, str(Path(__file__).parent))
