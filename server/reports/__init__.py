"""Evaluation reports published by ``onelamp eval --publish`` (docs/api.md#evaluation-reports)."""
