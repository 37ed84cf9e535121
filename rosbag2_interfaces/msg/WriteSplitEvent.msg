# The full path of the file that was finished and closed
string closed_file

# The full path of the new file that was created to continue recording
string opened_file

# The fully qualified node name of the event sender
string node_name
