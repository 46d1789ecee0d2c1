import os
import sys

# The checkers beside the tests are plain modules (no package).
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
