"""The shipped example powertrain models (.mdl sources)."""
