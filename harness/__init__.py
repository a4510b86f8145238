"""fmpy harness for the AUV controller FMUs: co-simulation master, the paper's
cases, metrics, figures, report, parameter studies and the CLI.

It drives the built FMUs and never imports the FMUs' own packages, so every
run executes the code the FMUs carry.
"""
