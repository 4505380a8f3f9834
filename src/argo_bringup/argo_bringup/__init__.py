"""Bring-up of the Argoverse suite: process launcher, bag recorder, demo, launch files."""
