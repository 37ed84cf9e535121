"""The bag: MCAP in the rosbag2 layout, written in batches, read chunk by chunk, salvaged after a crash, and
scheduled for replay.
"""
