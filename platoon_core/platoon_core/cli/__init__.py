"""The command-line layer of the core: argparse lives here and in the scripts, nowhere below."""
