"""What the tests of several packages share (on ``sys.path`` through pytest's ``pythonpath``)."""
