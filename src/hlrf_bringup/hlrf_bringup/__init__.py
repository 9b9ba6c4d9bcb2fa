"""hlrf_bringup: Starts the whole hlrf graph with one command; parameter files."""
