"""Command line: ``python -m dualgraph ...`` and the ``dualgraph`` script (all argparse lives here)."""
