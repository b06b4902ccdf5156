"""The operator console: a small ASGI server and its page beside the tick loop, never blocking it."""
