"""Low-level helpers every stage may use: errors, atomic writes, PNG coding, seeding, the SCTuple record, versions."""
