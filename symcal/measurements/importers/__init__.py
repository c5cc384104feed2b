"""Adapters that turn other people's data into symcal campaigns."""
