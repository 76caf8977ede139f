import os
import sys
from pathlib import Path

# The project root on sys.path, so tests import generators/, tests/, pyfmi_wrap/, hdl_sim/.
sys.path.insert(0, str(Path(__file__).parent))

# In CI the property tests draw a fixed sequence of examples (a landing must not depend on the
# draw); elsewhere every run explores new ones.
if os.environ.get("CI"):
    from hypothesis import settings
    settings.register_profile("ci", derandomize=True, database=None)
    settings.load_profile("ci")
