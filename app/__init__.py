"""The door: the `nicol-app` command line, configuration, the tick runner and benchmark front ends."""
