"""What a user runs: scenario files (schema, loading, building), the runner, the Table 3 reproduction and the
vehicle characterisation. Imports every layer below it; only the CLI imports it."""
