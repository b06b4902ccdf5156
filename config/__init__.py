"""The bottom room: reading the files a user names (bounded reads, YAML with file:line:col source maps) and the
one-line error type. Nothing here knows about NICOL, and nothing here imports another room."""
