"""A run: its checked configuration, the reference engine, the bag it writes and the run a bag recorded."""
