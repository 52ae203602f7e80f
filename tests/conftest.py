import sys
from pathlib import Path

# tests/reference holds independent reference implementations used only by tests.
sys.path.insert(0, str(Path(__file__).parent))
