"""The lab: what runs offline, never during a scenario (datasets, training, evaluation, benchmarks, the paper's
tables). It imports the runtime rooms; none of them imports it, except the CLI's one hook (`nicol.app.commands`)."""
