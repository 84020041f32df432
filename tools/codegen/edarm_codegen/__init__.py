"""edarm_codegen: ADRC/PD gain design, discretization, validation and C-header generation."""
