"""Studies on top of the power flow: profiles, sweeps, batches."""
