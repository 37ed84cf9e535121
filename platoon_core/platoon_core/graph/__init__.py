"""The graph contract: the run's topics, types and QoS, how far each writer may lead its readers, and the
messages' CDR encoding. The nodes adapt these; the recorder and the reference engine write the same graph.
"""
