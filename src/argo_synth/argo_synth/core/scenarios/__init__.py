"""Scenario sources: AV2 annotated logs, AV1 forecasting CSVs, the procedural town."""
