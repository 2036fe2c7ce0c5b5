"""Recordings: the MCAP file format, its reader and writer, replay, the CSV log."""
