"""Reports over runs and sweeps: tables, paper-style figures, findings."""
