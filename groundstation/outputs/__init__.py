"""What a run leaves behind and what reads it back: the run-output contract (``contract``), the results
writer, metrics, the Rerun recorder, the report figures and the sweep tables."""
