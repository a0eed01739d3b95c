"""What the tool says about a model and its runs: ``check`` (the text of ``gradflow-gen
check``), ``report`` (Markdown with the derived formulas), ``feasibility`` (what a run asks
of the actuators, reach times)."""
