"""Scenario families, one module (or small package) each, with their assets and frozen queries."""
