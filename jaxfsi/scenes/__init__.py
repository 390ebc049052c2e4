"""Scenes: plain functions that build a model and its initial state from typed parameters."""
