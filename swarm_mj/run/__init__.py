"""One run folder end to end: prepare -> fly -> metrics, staged writes, the scenario as flown, provenance."""
