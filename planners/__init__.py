"""Planner adapters, one module (or small package) per planner family."""
